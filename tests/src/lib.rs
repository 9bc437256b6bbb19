//! Integration tests across the twin's crates live in `tests/tests/`. This library compiles the
//! README's and every `docs/` page's Rust examples as doctests, so the pages cannot drift from
//! the code.
#![doc = include_str!("../../README.md")]

/// The `docs/` pages, each a module so that its code blocks run as doctests.
// markdown pages, written for GitHub: a `[i]` there is an index, not an intra-doc link
#[allow(clippy::doc_lazy_continuation, rustdoc::broken_intra_doc_links)]
pub mod docs {
    #[doc = include_str!("../../docs/people.md")]
    pub mod people {}
    #[doc = include_str!("../../docs/mvn-stream.md")]
    pub mod mvn_stream {}
    #[doc = include_str!("../../docs/avoidance.md")]
    pub mod avoidance {}
    #[doc = include_str!("../../docs/guiding.md")]
    pub mod guiding {}
    #[doc = include_str!("../../docs/fci.md")]
    pub mod fci {}
    #[doc = include_str!("../../docs/dynamics.md")]
    pub mod dynamics {}
    #[doc = include_str!("../../docs/real-arm.md")]
    pub mod real_arm {}
    #[doc = include_str!("../../docs/bridges.md")]
    pub mod bridges {}
    #[doc = include_str!("../../docs/reliability.md")]
    pub mod reliability {}
    #[doc = include_str!("../../docs/speed.md")]
    pub mod speed {}
    #[doc = include_str!("../../docs/safe-bounds.md")]
    pub mod safe_bounds {}
    #[doc = include_str!("../../docs/equations.md")]
    pub mod equations {}
    #[doc = include_str!("../../docs/conventions.md")]
    pub mod conventions {}
    #[doc = include_str!("../../docs/fci-protocol-notes.md")]
    pub mod fci_protocol_notes {}
}

/// The variable CI sets: a test whose outside reference (a Python or npm client, pinocchio,
/// an official libfranka build) is missing fails there instead of skipping.
pub const REQUIRE_REFERENCES: &str = "TWIN_REQUIRE_REFERENCES";

/// Says why a test's outside reference is missing: on a user's machine the test skips
/// (`SKIPPED: why` on stdout, and the caller returns); where [`REQUIRE_REFERENCES`] is set (CI,
/// which installs every reference) it panics, so that no run passes without its reference.
pub fn reference_missing(why: &str) {
    let required = std::env::var_os(REQUIRE_REFERENCES).is_some_and(|v| !v.is_empty() && v != "0");
    if required {
        panic!("the test's outside reference is missing ({REQUIRE_REFERENCES} is set): {why}");
    }
    println!("SKIPPED: {why}");
}

/// CI's Python interpreter (`TWIN_PYTHON`, a venv with the outside clients), or `None` after
/// [`reference_missing`] said which clients `what` needs it for.
pub fn python_or_skip(what: &str) -> Option<String> {
    match std::env::var("TWIN_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ => {
            reference_missing(&format!(
                "TWIN_PYTHON is not set (.ci/run sets it to a venv with {what})"
            ));
            None
        }
    }
}
