//! The fingerprint of every serocs LCM type equals what lcm-gen computes for the same `.lcm`
//! files: PyPI lcm 1.5.3's Python output (`_get_packed_fingerprint`) and Debian 1.3.1's C output
//! (the base constant of `__serocs_*_hash_recursive`).

use std::collections::BTreeMap;
use std::process::Command;

use serocs_bridge::lcm::types::ALL_TYPES;
use serocs_bridge::lcm::types::LcmType;
use serocs_bridge::lcm::types::serocs::*;

mod lcm_support;
use lcm_support::*;

fn base_hashes() -> BTreeMap<&'static str, u64> {
    [
        (Vec3::TYPE_NAME, Vec3::BASE_HASH),
        (HumanObservation::TYPE_NAME, HumanObservation::BASE_HASH),
        (HumanState::TYPE_NAME, HumanState::BASE_HASH),
        (Prediction::TYPE_NAME, Prediction::BASE_HASH),
        (RobotState::TYPE_NAME, RobotState::BASE_HASH),
        (RobotCommand::TYPE_NAME, RobotCommand::BASE_HASH),
        (Plan::TYPE_NAME, Plan::BASE_HASH),
        (Safety::TYPE_NAME, Safety::BASE_HASH),
        (Timing::TYPE_NAME, Timing::BASE_HASH),
        (Faults::TYPE_NAME, Faults::BASE_HASH),
        (LinkHealth::TYPE_NAME, LinkHealth::BASE_HASH),
        (HumanInput::TYPE_NAME, HumanInput::BASE_HASH),
        (
            serocs_bridge::lcm::types::serocs::Command::TYPE_NAME,
            serocs_bridge::lcm::types::serocs::Command::BASE_HASH,
        ),
        (CommandReply::TYPE_NAME, CommandReply::BASE_HASH),
    ]
    .into_iter()
    .collect()
}

#[test]
fn fingerprints_equal_lcm_gen_python_output() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let py = gen_python(dir.path());
    let script = r#"
import importlib, pkgutil, serocs
for _, name, _ in sorted(pkgutil.iter_modules(serocs.__path__)):
    cls = getattr(importlib.import_module("serocs." + name), name)
    print("serocs." + name, cls._get_packed_fingerprint().hex())
"#;
    let out = run(Command::new(python)
        .arg("-c")
        .arg(script)
        .env("PYTHONPATH", &py));
    let theirs: BTreeMap<String, u64> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let (n, h) = l.split_once(' ').unwrap();
            (n.to_string(), u64::from_str_radix(h, 16).unwrap())
        })
        .collect();
    let ours: BTreeMap<String, u64> = ALL_TYPES.iter().map(|(n, f)| (n.to_string(), *f)).collect();
    assert_eq!(
        ours.len(),
        lcm_files().len(),
        "ALL_TYPES must list every .lcm file"
    );
    assert_eq!(ours, theirs);
}

#[test]
fn base_hashes_equal_lcm_gen_c_output() {
    let Some(lcm_gen) = serocs_tests::require_peer("lcm-gen") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("c");
    std::fs::create_dir_all(&c).unwrap();
    run(Command::new(lcm_gen)
        .arg("-c")
        .arg("--c-cpath")
        .arg(&c)
        .arg("--c-hpath")
        .arg(&c)
        .args(lcm_files()));
    let mut theirs = BTreeMap::new();
    for entry in std::fs::read_dir(&c).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|x| x != "c") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let stem = path.file_stem().unwrap().to_str().unwrap();
        let name = stem.replacen("serocs_", "serocs.", 1);
        let marker = "uint64_t hash = (uint64_t)0x";
        let at = text
            .find(marker)
            .unwrap_or_else(|| panic!("no base hash in {}", path.display()))
            + marker.len();
        let hex: String = text[at..]
            .chars()
            .take_while(|c| c.is_ascii_hexdigit())
            .collect();
        theirs.insert(name, u64::from_str_radix(&hex, 16).unwrap());
    }
    let ours: BTreeMap<String, u64> = base_hashes()
        .into_iter()
        .map(|(n, h)| (n.to_string(), h))
        .collect();
    assert_eq!(ours, theirs);
}
