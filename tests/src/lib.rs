//! Integration tests across the twin's crates live in `tests/tests/`. This library compiles the
//! README's Rust examples as doctests, so the README cannot drift from the code.
#![doc = include_str!("../../README.md")]
