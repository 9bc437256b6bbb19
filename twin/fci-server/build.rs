//! Builds the twin's model library (crate `twin-fci-models`, a cdylib) for the server to carry
//! in its own bytes: libfranka 0.9's `loadModel()` downloads it, and a twin installed with
//! `cargo install` (which copies the binary alone) must still have it. A cdylib cannot be a
//! dependency's artifact on stable cargo, so it is built here by a cargo of its own, into this
//! build's `OUT_DIR`, with the profile of this build and the workspace's lock file.

use std::path::{Path, PathBuf};
use std::process::Command;

fn main() {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let root = manifest.join("../..");
    let models = root.join("twin/fci-models");
    for watched in [
        models.join("src"),
        models.join("Cargo.toml"),
        root.join("twin/model/src"),
        root.join("twin/model/Cargo.toml"),
        root.join("twin/types/src"),
        root.join("data/panda"),
        root.join("Cargo.lock"),
    ] {
        println!("cargo:rerun-if-changed={}", watched.display());
    }
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets it"));
    let target_dir = out.join("model-library");
    let release = std::env::var("PROFILE").as_deref() == Ok("release");
    let target = std::env::var("TARGET").expect("cargo sets it");
    let host = std::env::var("HOST").expect("cargo sets it");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());

    let mut build = Command::new(cargo);
    build
        .arg("build")
        .arg("--lib")
        .arg("--manifest-path")
        .arg(models.join("Cargo.toml"))
        .arg("--target-dir")
        .arg(&target_dir);
    if release {
        build.arg("--release");
    }
    if target != host {
        build.args(["--target", &target]);
    }
    // the library is built as a plain build of its own: no wrapper (clippy's), no flags meant for
    // this crate (a fuzzer's instrumentation), no target directory but its own
    for var in [
        "RUSTC_WRAPPER",
        "RUSTC_WORKSPACE_WRAPPER",
        "CLIPPY_ARGS",
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_TARGET_DIR",
        "CARGO_BUILD_TARGET_DIR",
        "CARGO_BUILD_BUILD_DIR",
    ] {
        build.env_remove(var);
    }
    let status = build
        .status()
        .unwrap_or_else(|e| panic!("could not run cargo to build the model library: {e}"));
    assert!(
        status.success(),
        "building the model library (twin/fci-models) failed: {status}"
    );

    let name = format!(
        "{}twin_fci_models{}",
        std::env::var("CARGO_CFG_TARGET_OS")
            .map(|os| dll_prefix(&os))
            .unwrap_or("lib"),
        std::env::var("CARGO_CFG_TARGET_OS")
            .map(|os| dll_suffix(&os))
            .unwrap_or(".so")
    );
    let profile_dir = if target != host {
        target_dir.join(&target)
    } else {
        target_dir.clone()
    }
    .join(if release { "release" } else { "debug" });
    let built = profile_dir.join(&name);
    let embedded = out.join(&name);
    copy(&built, &embedded);
    println!(
        "cargo:rustc-env=TWIN_FCI_MODEL_LIBRARY_BUILT={}",
        embedded.display()
    );
}

fn copy(from: &Path, to: &Path) {
    std::fs::copy(from, to).unwrap_or_else(|e| {
        panic!(
            "the model library was built but {} could not be copied to {}: {e}",
            from.display(),
            to.display()
        )
    });
}

fn dll_prefix(os: &str) -> &'static str {
    if os == "windows" {
        ""
    } else {
        "lib"
    }
}

fn dll_suffix(os: &str) -> &'static str {
    match os {
        "windows" => ".dll",
        "macos" | "ios" => ".dylib",
        _ => ".so",
    }
}
