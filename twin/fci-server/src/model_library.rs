//! The model library a libfranka 0.9 client's `Robot::loadModel()` asks for (`LoadModelLibrary`,
//! robot server version 5 only: version 10 clients build their model from the URDF of
//! `GetRobotModel`): the twin's own, crate `twin-fci-models`, a cdylib exporting the functions
//! of libfranka's `libfcimodels.h` computed with `twin-model`.
//!
//! Where its bytes come from: cargo builds the cdylib whenever it builds this crate (a
//! dependency edge), into the target directory's `deps/` (`target/debug/deps/
//! libtwin_fci_models.so`), and beside the binaries when the package itself is built. The
//! server reads it once, on a thread of its own as it binds (the file is a few hundred kB to
//! a MB: no file is read on the cycle thread; a rebuilt library is served from the next
//! start), from the first of:
//!
//! 1. the file `TWIN_FCI_MODEL_LIBRARY` names, if that variable is set (and nothing else);
//! 2. `deps/libtwin_fci_models.so` beside the running executable (a `cargo build` or
//!    `cargo run` of the `twin` binary; the test binaries, which live in `deps/`, find it at
//!    3);
//! 3. `libtwin_fci_models.so` beside the running executable (an installation that copies the
//!    library next to the binary).
//!
//! A library that is missing is an `Error` status (libfranka: "Server reports error when
//! loading model library") and a log line naming every place looked at. So is a client whose
//! architecture or system is not the one the library was built for: the twin has the library
//! cargo built for its own target only. Nothing outside these paths is read (never Franka's
//! library, never a system path).

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use franka_fci::service::{Architecture, System};

/// The variable that names the library file, overriding the search beside the executable.
pub const ENV: &str = "TWIN_FCI_MODEL_LIBRARY";

/// The target the library beside this binary was built for (cargo builds both for one
/// target): `None` where libfranka has no code for it.
pub fn built_for() -> (Option<Architecture>, Option<System>) {
    let arch = if cfg!(target_arch = "x86_64") {
        Some(Architecture::X64)
    } else if cfg!(target_arch = "x86") {
        Some(Architecture::X86)
    } else if cfg!(target_arch = "aarch64") {
        Some(Architecture::Arm64)
    } else if cfg!(target_arch = "arm") {
        Some(Architecture::Arm)
    } else {
        None
    };
    let system = if cfg!(target_os = "linux") {
        Some(System::Linux)
    } else if cfg!(target_os = "windows") {
        Some(System::Windows)
    } else {
        None
    };
    (arch, system)
}

/// The places looked at, in order: the variable's file alone when it is set, else `deps/` and
/// the directory of `exe`.
pub fn candidates(env: Option<OsString>, exe: Option<&Path>) -> Vec<PathBuf> {
    if let Some(p) = env.filter(|p| !p.is_empty()) {
        return vec![PathBuf::from(p)];
    }
    let name = twin_fci_models::library_file_name();
    match exe.and_then(Path::parent) {
        Some(dir) => vec![dir.join("deps").join(&name), dir.join(name)],
        None => Vec::new(),
    }
}

/// The library found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Found {
    pub path: PathBuf,
    pub bytes: Vec<u8>,
}

/// The first candidate that reads as a file; else why not, naming each place.
pub fn read_first(candidates: &[PathBuf]) -> Result<Found, String> {
    let mut tried = Vec::new();
    for path in candidates {
        match std::fs::read(path) {
            Ok(bytes) if !bytes.is_empty() => {
                return Ok(Found {
                    path: path.clone(),
                    bytes,
                })
            }
            Ok(_) => tried.push(format!("{} (empty)", path.display())),
            Err(e) => tried.push(format!("{} ({e})", path.display())),
        }
    }
    if tried.is_empty() {
        return Err(
            "the twin's model library was not found: the running executable's \
                    directory is unknown"
                .into(),
        );
    }
    Err(format!(
        "the twin's model library was not found; looked at {} (build it with `cargo build`, \
         which builds it with the twin, or name the file in {ENV})",
        tried.join(", ")
    ))
}

/// The library as read once: filled by [`preload`]'s thread.
pub type Preloaded = Arc<OnceLock<Result<Found, String>>>;

/// Starts reading the library beside the running executable (or `TWIN_FCI_MODEL_LIBRARY`'s
/// file) on a thread of its own; read on the caller's thread if none can start.
pub fn preload() -> Preloaded {
    let cell: Preloaded = Arc::new(OnceLock::new());
    let read = || {
        let exe = std::env::current_exe().ok();
        read_first(&candidates(std::env::var_os(ENV), exe.as_deref()))
    };
    let filler = cell.clone();
    let spawned = std::thread::Builder::new()
        .name("fci-model-library".into())
        .spawn(move || {
            let _ = filler.set(read());
        });
    if spawned.is_err() {
        let _ = cell.set(read());
    }
    cell
}

/// The library for a client that asks for `architecture` and `system` (the request's codes),
/// or why the twin has none for it; waits for the preload only if it is still reading.
pub fn for_client(architecture: u8, system: u8, library: &Preloaded) -> Result<&Found, String> {
    let (arch, sys) = (
        Architecture::from_code(architecture),
        System::from_code(system),
    );
    let asked = format!(
        "{} {}",
        arch.map_or_else(
            || format!("architecture {architecture}"),
            |a| a.name().into()
        ),
        sys.map_or_else(|| format!("system {system}"), |s| s.name().into()),
    );
    let built = built_for();
    if (arch, sys) != built || arch.is_none() || sys.is_none() {
        let ours = match built {
            (Some(a), Some(s)) => format!("{} {}", a.name(), s.name()),
            _ => "a target libfranka does not name".into(),
        };
        return Err(format!(
            "the client asks for a model library for {asked}; the twin has the one cargo built \
             for its own target, {ours}"
        ));
    }
    library.wait().as_ref().map_err(Clone::clone)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_variable_alone_or_beside_the_executable() {
        let name = twin_fci_models::library_file_name();
        let exe = Path::new("/r/target/debug/twin");
        assert_eq!(
            candidates(None, Some(exe)),
            [
                PathBuf::from("/r/target/debug/deps").join(&name),
                PathBuf::from("/r/target/debug").join(&name)
            ]
        );
        assert_eq!(
            candidates(Some("/x/lib.so".into()), Some(exe)),
            [PathBuf::from("/x/lib.so")]
        );
        assert_eq!(candidates(Some("".into()), Some(exe)).len(), 2);
        assert!(candidates(None, None).is_empty());
    }

    #[test]
    fn a_missing_library_names_every_place_looked_at() {
        let dir = std::env::temp_dir().join(format!("twin-model-lib-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b) = (dir.join("missing.so"), dir.join("present.so"));
        let err = read_first(std::slice::from_ref(&a)).unwrap_err();
        assert!(
            err.contains(&a.display().to_string()) && err.contains(ENV),
            "{err}"
        );
        std::fs::write(&b, b"\x7fELF").unwrap();
        let found = read_first(&[a, b.clone()]).unwrap();
        assert_eq!((found.path, found.bytes), (b, b"\x7fELF".to_vec()));
        let _ = std::fs::remove_dir_all(dir);
    }

    /// The test binary lives in `deps/`, where cargo built the cdylib as this crate's
    /// dependency.
    #[test]
    fn the_library_cargo_built_is_found_for_this_target() {
        let (a, s) = built_for();
        let (Some(a), Some(s)) = (a, s) else {
            println!("SKIPPED: a target libfranka has no model library for");
            return;
        };
        if std::env::var_os(ENV).is_some() {
            println!("SKIPPED: {ENV} is set");
            return;
        }
        let library = preload();
        let found = for_client(a.code(), s.code(), &library).unwrap();
        assert!(found.bytes.len() > 1000, "{}", found.path.display());
        if cfg!(target_os = "linux") {
            assert_eq!(&found.bytes[..4], b"\x7fELF");
        }
        let other = Architecture::ALL.into_iter().find(|x| *x != a).unwrap();
        let err = for_client(other.code(), s.code(), &library).unwrap_err();
        assert!(err.contains(other.name()), "{err}");
        assert!(for_client(a.code(), 7, &library)
            .unwrap_err()
            .contains("system 7"));
    }
}
