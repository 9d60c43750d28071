//! Generates the Rust codec of every `.lcm` file under `lcm/` (the serocs types) and under
//! `tests/lcm/` (fixtures for the codec's own tests) with `serocs-lcm-gen`.

use std::path::Path;

fn generate(dir: &str, out: &Path) {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("reading {dir}: {e}"))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .collect();
    files.sort();
    println!("cargo:rerun-if-changed={dir}");
    let texts: Vec<(String, String)> = files
        .iter()
        .map(|p| {
            println!("cargo:rerun-if-changed={}", p.display());
            let text =
                std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            (p.display().to_string(), text)
        })
        .collect();
    let sources: Vec<(&str, &str)> = texts
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    let code = serocs_lcm_gen::generate(&sources, "::serocs_lcm_types")
        .unwrap_or_else(|e| panic!("LCM generation failed: {e}"));
    std::fs::write(out, code).expect("writing generated code");
}

fn main() {
    let out = std::path::PathBuf::from(std::env::var_os("OUT_DIR").expect("OUT_DIR"));
    generate("lcm", &out.join("serocs_types.rs"));
    generate("tests/lcm", &out.join("fixture_types.rs"));
}
