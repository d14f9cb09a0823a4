//! Finding and loading ONNX Runtime at run time, for every model the crate runs
//! (the MiniLM embedder, the crack segmenter). `ort` is built with
//! `load-dynamic`, so nothing is downloaded or linked at build time: the library
//! is the official `onnxruntime==1.31.1` wheel's `libonnxruntime.so.1.*`, named by
//! `ORT_DYLIB_PATH` or found in the project venv that `tools/setup.sh` makes.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::environment::Environment;

use crate::{Error, Result};

/// The wheel `tools/setup.sh` installs; `ort`'s `api-31` needs at least 1.31.
pub const ONNXRUNTIME_WHEEL: &str = "onnxruntime==1.31.1";

/// What every "not found" error tells the reader to do.
const FIX: &str = "run `bash tools/setup.sh` (installs onnxruntime==1.31.1 into ~/.cache/twinvault-venv) \
                   or set ORT_DYLIB_PATH to a libonnxruntime.so of version 1.31 or newer";

/// The error of `backend` (a model on ONNX Runtime) with `reason`.
pub(crate) fn backend_error(backend: &str, reason: impl Into<String>) -> Error {
    Error::Backend {
        backend: backend.into(),
        reason: reason.into(),
    }
}

/// The venv `tools/setup.sh` installs Python packages into.
fn project_venv() -> Option<PathBuf> {
    if let Some(v) = std::env::var_os("TWINVAULT_VENV") {
        return Some(PathBuf::from(v));
    }
    std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/twinvault-venv"))
}

/// The ONNX Runtime shared library in `venv`'s `onnxruntime` package, if installed.
pub fn library_in_venv(venv: &Path) -> Option<PathBuf> {
    let mut found = Vec::new();
    for lib in ["lib", "lib64"] {
        let Ok(pythons) = std::fs::read_dir(venv.join(lib)) else {
            continue;
        };
        for python in pythons.flatten() {
            let capi = python.path().join("site-packages/onnxruntime/capi");
            let Ok(files) = std::fs::read_dir(&capi) else {
                continue;
            };
            // The wheel also ships libonnxruntime_providers_shared.so, which is not the runtime.
            found.extend(files.flatten().map(|f| f.path()).filter(|p| {
                p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                    n.starts_with("libonnxruntime.so")
                        || n.starts_with("libonnxruntime.") && n.ends_with(".dylib")
                })
            }));
        }
    }
    found.sort();
    found.pop()
}

/// Where ONNX Runtime is: `ORT_DYLIB_PATH`, else the project venv's wheel.
pub fn library_path() -> Result<PathBuf> {
    find_library().map_err(|e| backend_error("ONNX Runtime", e))
}

/// [`library_path`], or why there is none.
fn find_library() -> std::result::Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(format!(
                "ORT_DYLIB_PATH names {}, which is not a file; {FIX}",
                p.display()
            ))
        };
    }
    let venv = project_venv();
    venv.as_deref().and_then(library_in_venv).ok_or_else(|| {
        let place = venv.map_or("no venv (HOME is unset)".into(), |v| {
            v.display().to_string()
        });
        format!(
            "ONNX Runtime (libonnxruntime.so from {ONNXRUNTIME_WHEEL}) is not installed in {place} \
             and ORT_DYLIB_PATH is unset; {FIX}"
        )
    })
}

/// The process's one ONNX Runtime environment (`ort` allows one), loaded on first
/// use; a failure is reported as `backend`'s.
pub(crate) fn environment(backend: &str) -> Result<&'static Environment> {
    static ENV: OnceLock<std::result::Result<Environment, String>> = OnceLock::new();
    let env = ENV.get_or_init(|| {
        let path = find_library()?;
        let builder =
            ort::init_from(&path).map_err(|e| format!("loading {}: {e}; {FIX}", path.display()))?;
        builder
            .with_name("twinvault")
            .build()
            .map_err(|e| format!("starting ONNX Runtime from {}: {e}", path.display()))
    });
    env.as_ref().map_err(|e| backend_error(backend, e.clone()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_venv_without_onnxruntime_has_no_library() {
        let dir = std::env::temp_dir().join(format!("twinvault-no-ort-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("lib/python3.11/site-packages")).unwrap();
        assert_eq!(library_in_venv(&dir), None);
        let capi = dir.join("lib/python3.11/site-packages/onnxruntime/capi");
        std::fs::create_dir_all(&capi).unwrap();
        std::fs::write(capi.join("libonnxruntime_providers_shared.so"), b"").unwrap();
        std::fs::write(capi.join("libonnxruntime.so.1.31.1"), b"").unwrap();
        assert_eq!(
            library_in_venv(&dir),
            Some(capi.join("libonnxruntime.so.1.31.1"))
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
