//! The repository stands alone: no document, report, comment or source points into a
//! development machine's directories or to data outside the repository. A user's fresh clone
//! has neither, so such a path is a reference nobody can follow.

use std::path::{Path, PathBuf};

/// Path fragments that only exist on a development machine. Built by concatenation so this
/// file does not match itself.
fn forbidden() -> Vec<String> {
    [
        ["/wo", "rk/"].concat(),
        ["../sha", "red/"].concat(),
        ["sha", "red/notes"].concat(),
        ["sha", "red/seed"].concat(),
        ["sha", "red/data"].concat(),
        ["/ho", "me/"].concat(),
    ]
    .into()
}

/// Directories whose files are checked, relative to the workspace root; build outputs, the
/// git directory, installed peers and the shipped recordings (numbers only) are not.
const CHECKED: &[&str] = &[
    "README.md",
    "docs",
    "control",
    "bridge",
    "lcm_types",
    "ros1_msgs",
    "tests",
    "scripts",
    "fuzz",
    "data/human_assembly/README.md",
    "Cargo.toml",
];

fn files(p: &Path, out: &mut Vec<PathBuf>) {
    if p.is_file() {
        out.push(p.to_path_buf());
        return;
    }
    let Ok(dir) = std::fs::read_dir(p) else {
        return;
    };
    for e in dir.flatten() {
        let path = e.path();
        let name = e.file_name();
        let name = name.to_string_lossy();
        if name == "target" || name.starts_with('.') || name == "corpus" || name == "artifacts" {
            continue;
        }
        files(&path, out);
    }
}

#[test]
fn no_file_points_into_a_development_machine() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut all = Vec::new();
    for c in CHECKED {
        files(&root.join(c), &mut all);
    }
    assert!(
        all.len() > 100,
        "found only {} files under {root:?}",
        all.len()
    );
    let forbidden = forbidden();
    let mut hits = Vec::new();
    for f in &all {
        let Ok(text) = std::fs::read_to_string(f) else {
            continue; // binary files
        };
        for (n, line) in text.lines().enumerate() {
            if let Some(bad) = forbidden.iter().find(|b| line.contains(b.as_str())) {
                let rel = f.strip_prefix(&root).unwrap_or(f);
                hits.push(format!(
                    "{}:{}: `{bad}` in {}",
                    rel.display(),
                    n + 1,
                    line.trim()
                ));
            }
        }
    }
    assert!(
        hits.is_empty(),
        "machine paths in the repository:\n{}",
        hits.join("\n")
    );
}

#[test]
fn the_shipped_recordings_come_with_their_licence() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/human_assembly");
    let licence =
        std::fs::read_to_string(root.join("LICENSE")).expect("data/human_assembly/LICENSE");
    assert!(licence.contains("MIT License"));
    let set =
        serocs_control::data::human_assembly::load(&root, 20.0).expect("the shipped set loads");
    assert_eq!(set.trajectories.len(), 20, "5 tasks x 2 people x 2 trials");
}
