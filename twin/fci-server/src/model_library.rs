//! The model library a libfranka 0.9 client's `Robot::loadModel()` asks for (`LoadModelLibrary`,
//! robot server version 5 only: version 10 clients build their model from the URDF of
//! `GetRobotModel`): the twin's own, crate `twin-fci-models`, a cdylib exporting the functions
//! of libfranka's `libfcimodels.h` computed with `twin-model`.
//!
//! Where its bytes come from: this crate's build script builds the cdylib (with the build's
//! profile) and the server carries it in its own bytes ([`EMBEDDED`]), so a twin copied alone
//! (`cargo install`, a binary moved to the lab's machine) serves it as `cargo run` does. The
//! file `TWIN_FCI_MODEL_LIBRARY` names, if that variable is set, is served instead (a library
//! of one's own, or the check of a missing one); it is read once, on a thread of its own as the
//! server binds, never on the cycle thread.
//!
//! A library that is missing is an `Error` status (libfranka: "Server reports error when
//! loading model library") and a log line naming the file looked at. So is a client whose
//! architecture or system is not the one the library was built for: the twin has the library
//! built for its own target only. Nothing else is read (never Franka's library, never a system
//! path).

use std::borrow::Cow;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use franka_fci::service::{Architecture, System};

/// The variable that names a library file to serve instead of the embedded one.
pub const ENV: &str = "TWIN_FCI_MODEL_LIBRARY";

/// The twin's model library as the build script built it for this binary's target and profile.
pub static EMBEDDED: &[u8] = include_bytes!(env!("TWIN_FCI_MODEL_LIBRARY_BUILT"));

/// The target the embedded library was built for (the build script builds it for the server's
/// own): `None` where libfranka has no code for it.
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

/// Where a served library came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// The library built with this binary, in its bytes.
    Embedded,
    /// The file `TWIN_FCI_MODEL_LIBRARY` named.
    File(PathBuf),
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::Embedded => write!(f, "built with this binary"),
            Source::File(p) => write!(f, "{} (from {ENV})", p.display()),
        }
    }
}

/// The library found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Found {
    pub source: Source,
    pub bytes: Cow<'static, [u8]>,
}

/// The embedded library.
pub fn embedded() -> Found {
    Found {
        source: Source::Embedded,
        bytes: Cow::Borrowed(EMBEDDED),
    }
}

/// The library `TWIN_FCI_MODEL_LIBRARY`'s value `env` names when set (and not empty), else the
/// embedded one; a named file that cannot be read is why, with its path.
pub fn resolve(env: Option<OsString>) -> Result<Found, String> {
    let Some(path) = env.filter(|p| !p.is_empty()).map(PathBuf::from) else {
        return Ok(embedded());
    };
    read_file(&path)
}

/// The library in the file `path`.
pub fn read_file(path: &Path) -> Result<Found, String> {
    match std::fs::read(path) {
        Ok(bytes) if !bytes.is_empty() => Ok(Found {
            source: Source::File(path.to_path_buf()),
            bytes: Cow::Owned(bytes),
        }),
        Ok(_) => Err(format!(
            "the model library {} that {ENV} names is empty",
            path.display()
        )),
        Err(e) => Err(format!(
            "the model library {} that {ENV} names could not be read ({e}); unset {ENV} to \
             serve the one built with the twin",
            path.display()
        )),
    }
}

/// Writes the embedded library to `path` (`twin model-library`: the library a libfranka 0.9
/// client would download, for a look at it or for a client of one's own).
pub fn write_embedded(path: &Path) -> std::io::Result<()> {
    std::fs::write(path, EMBEDDED)
}

/// The library as read once: filled by [`preload`]'s thread.
pub type Preloaded = Arc<OnceLock<Result<Found, String>>>;

/// The library to serve: the embedded one at once, or the file `TWIN_FCI_MODEL_LIBRARY` names,
/// read on a thread of its own (on the caller's if none can start).
pub fn preload() -> Preloaded {
    let cell: Preloaded = Arc::new(OnceLock::new());
    let env = std::env::var_os(ENV).filter(|p| !p.is_empty());
    if env.is_none() {
        let _ = cell.set(Ok(embedded()));
        return cell;
    }
    let filler = cell.clone();
    let read = move || resolve(env);
    let spawned = std::thread::Builder::new()
        .name("fci-model-library".into())
        .spawn({
            let read = read.clone();
            move || {
                let _ = filler.set(read());
            }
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
            "the client asks for a model library for {asked}; the twin has the one built \
             for its own target, {ours}"
        ));
    }
    library.wait().as_ref().map_err(Clone::clone)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_variable_names_the_file_else_the_embedded_library() {
        assert_eq!(resolve(None).unwrap(), embedded());
        assert_eq!(resolve(Some("".into())).unwrap(), embedded());
        let dir = std::env::temp_dir().join(format!("twin-model-lib-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b) = (dir.join("missing.so"), dir.join("present.so"));
        let err = resolve(Some(a.clone().into())).unwrap_err();
        assert!(
            err.contains(&a.display().to_string()) && err.contains(ENV),
            "{err}"
        );
        std::fs::write(&b, b"\x7fELF").unwrap();
        let found = resolve(Some(b.clone().into())).unwrap();
        assert_eq!(found.source, Source::File(b));
        assert_eq!(&*found.bytes, b"\x7fELF");
        let _ = std::fs::remove_dir_all(dir);
    }

    /// The bytes the build script embedded are the library cargo builds from `twin-fci-models`:
    /// a shared object exporting every symbol libfranka 0.9 resolves.
    #[test]
    fn the_embedded_library_is_a_shared_object_for_this_target() {
        let (a, s) = built_for();
        let (Some(a), Some(s)) = (a, s) else {
            println!("SKIPPED: a target libfranka has no model library for");
            return;
        };
        if std::env::var_os(ENV).is_some() {
            println!("SKIPPED: {ENV} is set");
            return;
        }
        assert!(EMBEDDED.len() > 1000);
        if cfg!(target_os = "linux") {
            assert_eq!(&EMBEDDED[..4], b"\x7fELF");
            // a shared object (ET_DYN), not an executable
            assert_eq!(u16::from_le_bytes([EMBEDDED[16], EMBEDDED[17]]), 3);
        }
        for symbol in twin_fci_models::SYMBOLS {
            assert!(
                EMBEDDED
                    .windows(symbol.len())
                    .any(|w| w == symbol.as_bytes()),
                "{symbol} exported"
            );
        }
        let library = preload();
        let found = for_client(a.code(), s.code(), &library).unwrap();
        assert_eq!(found.source, Source::Embedded);
        let other = Architecture::ALL.into_iter().find(|x| *x != a).unwrap();
        let err = for_client(other.code(), s.code(), &library).unwrap_err();
        assert!(err.contains(other.name()), "{err}");
        assert!(for_client(a.code(), 7, &library)
            .unwrap_err()
            .contains("system 7"));
    }
}
