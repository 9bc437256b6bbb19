//! The fuzz targets' findings and seeds, replayed on the stable toolchain: every input saved in
//! `tests/fuzz/regressions/TARGET/` (each one crashed a decoder once, see the fuzzing table of
//! `docs/reliability.md`) and every seed in `tests/fuzz/corpus/TARGET/` goes through the same
//! target body as `cargo fuzz` runs (`tests/fuzz/src/lib.rs`, included here), which asserts each
//! decoder's property beyond not panicking.

#[allow(dead_code)]
#[path = "../fuzz/src/lib.rs"]
mod bodies;

use std::path::{Path, PathBuf};

fn inputs(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
        .unwrap_or_default();
    files.retain(|p| p.is_file() && p.file_name().is_some_and(|n| n != ".gitkeep"));
    files.sort();
    files
}

fn replay(kind: &str) -> usize {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz")
        .join(kind);
    let mut failures = Vec::new();
    let mut count = 0;
    for (target, body) in bodies::TARGETS {
        for file in inputs(&root.join(target)) {
            let data = std::fs::read(&file).expect("readable input");
            count += 1;
            if std::panic::catch_unwind(|| body(&data)).is_err() {
                failures.push(format!("{target}: {}", file.display()));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "inputs that fail:\n{}",
        failures.join("\n")
    );
    count
}

#[test]
fn every_saved_crash_is_fixed() {
    let n = replay("regressions");
    println!("{n} saved findings replayed");
}

#[test]
fn every_seed_decodes_through_its_target() {
    let n = replay("corpus");
    // every target has seeds
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus");
    for (target, _) in bodies::TARGETS {
        assert!(
            !inputs(&root.join(target)).is_empty(),
            "no seeds for {target}"
        );
    }
    println!("{n} seeds replayed");
}
