//! Fuzzing as a habit, on stable and in CI: every seed (fuzz/corpus/<target>/) and every crash
//! input found so far (fuzz/artifacts/<target>/) goes through the body of its cargo-fuzz
//! target, the very function the fuzzer calls (fuzz/entries.rs, included here), so a decoder
//! change that brings a fixed crash back fails `cargo test`, not only a nightly fuzz run.
//! Each input runs on a thread of its own so a panic names the file. `scripts/fuzz` runs the
//! real fuzzer (nightly, not in CI).

#[path = "../../fuzz/entries.rs"]
mod entries;

use std::path::{Path, PathBuf};

use serocs_tests::workspace_root;

/// A fuzz target's body.
type Body = fn(&[u8]);

/// Every target of fuzz/Cargo.toml, with its body.
const TARGETS: [(&str, Body); 10] = [
    ("config_parse", entries::config_parse::run),
    ("fanuc_decode", entries::fanuc_decode::run),
    ("lcm_eventlog", entries::lcm_eventlog::run),
    ("lcm_message", entries::lcm_message::run),
    ("lcm_packet", entries::lcm_packet::run),
    ("lcm_ros1", entries::lcm_ros1::run),
    ("record_replay", entries::record_replay::run),
    ("ros1_header", entries::ros1_header::run),
    ("ros1_tf_buffer", entries::ros1_tf_buffer::run),
    ("ros1_xmlrpc", entries::ros1_xmlrpc::run),
];

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.retain(|p| p.is_file());
    v.sort();
    v
}

#[test]
fn every_fuzz_target_is_listed_here() {
    let manifest = std::fs::read_to_string(workspace_root().join("fuzz/Cargo.toml")).unwrap();
    let declared: Vec<&str> = manifest
        .lines()
        .filter_map(|l| l.strip_prefix("name = \""))
        .filter_map(|l| l.strip_suffix('"'))
        .filter(|n| *n != "serocs-fuzz")
        .collect();
    let mut listed: Vec<&str> = TARGETS.iter().map(|t| t.0).collect();
    let mut declared = declared.clone();
    listed.sort();
    declared.sort();
    assert_eq!(listed, declared, "fuzz/Cargo.toml targets vs this test");
}

#[test]
fn every_seed_and_crash_input_runs_clean() {
    let root = workspace_root().join("fuzz");
    let mut failures = Vec::new();
    let mut total = 0;
    for (name, run) in TARGETS {
        let seeds = files(&root.join("corpus").join(name));
        assert!(
            seeds.len() >= 2,
            "fuzz/corpus/{name}: {} seed files; every target keeps valid inputs as seeds",
            seeds.len()
        );
        let crashes = files(&root.join("artifacts").join(name));
        for path in seeds.into_iter().chain(crashes) {
            let data = std::fs::read(&path).unwrap();
            // Bounded: the committed inputs are small files.
            assert!(data.len() <= 256 * 1024, "{}: too large", path.display());
            total += 1;
            let outcome = std::thread::Builder::new()
                .name(format!("fuzz-{name}"))
                .spawn(move || run(&data))
                .unwrap()
                .join();
            if outcome.is_err() {
                failures.push(path.display().to_string());
            }
        }
    }
    assert!(failures.is_empty(), "inputs that panicked: {failures:?}");
    assert!(total >= 2 * TARGETS.len());
}

/// The MCAP seeds are what they claim to be (three std_msgs/String messages on `/chatter`, in
/// an uncompressed chunk, an lz4 chunk, outside chunks, or cut after the chunk), as serocs'
/// own replay reader sees them: the fuzzer starts from valid recordings.
#[test]
fn the_mcap_seeds_are_valid_recordings() {
    use serocs_bridge::record::scan::{ScanEnd, ScanOptions, check};
    let dir = workspace_root().join("fuzz/corpus/record_replay");
    for (name, complete) in [
        ("chunked_ros1", true),
        ("unchunked_ros1", true),
        ("lz4_chunk", true),
        ("cut_after_chunk", false),
    ] {
        let bytes = std::fs::read(dir.join(name)).unwrap();
        let r = check(std::io::Cursor::new(bytes), ScanOptions::default()).unwrap();
        assert_eq!(r.stats.messages, 3, "{name}: {r}");
        assert_eq!(r.stats.skipped_total(), 0, "{name}: {r}");
        assert_eq!(r.end == ScanEnd::Complete, complete, "{name}: {r}");
        assert_eq!(
            r.topics,
            vec![("/chatter".to_string(), "std_msgs/String".to_string(), 3)],
            "{name}"
        );
    }
}
