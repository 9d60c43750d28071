//! Shared helpers of the workspace integration tests.
//!
//! Tests that need a real peer call [`require_peer`]: in CI (`CI` set) a missing peer is a
//! failure; locally the test is skipped, loudly, so nobody mistakes a skip for a pass.

use std::path::PathBuf;

pub mod xwd;

/// Where a real peer executable is, or `None` when it is missing and the test may skip.
///
/// `what` is the executable's path or name on `PATH`. Panics when the peer is missing and
/// the `CI` environment variable is set: peers must be installed by the test command there.
pub fn require_peer(what: &str) -> Option<PathBuf> {
    if let Some(path) = find_executable(what) {
        return Some(path);
    }
    if std::env::var_os("CI").is_some() {
        panic!("peer `{what}` is missing and CI is set: scripts/test must install it");
    }
    eprintln!(
        "\n\x1b[1;33m*** SKIPPED: peer `{what}` is not installed (run scripts/test to install it). \
         This test did NOT run. ***\x1b[0m\n"
    );
    None
}

/// Finds an executable by absolute path or on `PATH`.
pub fn find_executable(what: &str) -> Option<PathBuf> {
    let p = PathBuf::from(what);
    if p.is_absolute() {
        return p.is_file().then_some(p);
    }
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|dir| dir.join(what))
            .find(|candidate| candidate.is_file())
    })
}

/// The workspace root (the folder holding the top-level `Cargo.toml`).
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Builds (if needed) and returns the `serocs` binary of this workspace (debug profile,
/// `--locked`). Panics with cargo's output when the build fails.
pub fn serocs_binary() -> PathBuf {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .current_dir(workspace_root())
        .args([
            "build",
            "-p",
            "serocs-bridge",
            "--bin",
            "serocs",
            "--locked",
        ])
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "building serocs: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target"))
        .join("debug/serocs")
}

/// Reads a child's output stream to the end on a thread of its own (a child blocks when a pipe
/// nobody reads fills up), giving the text when joined; `None` gives an empty text.
pub fn drain(
    stream: Option<impl std::io::Read + Send + 'static>,
) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(mut r) = stream {
            let _ = r.read_to_string(&mut s);
        }
        s
    })
}
