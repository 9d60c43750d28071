//! Generates the Rust message types of this crate from the vendored `.msg` files under
//! `msg/<package>/<Type>.msg` (and the services of `msg/<package>/<Type>.srv`), with md5sums
//! and full definitions computed by the genmsg algorithm (see `build/genmsg.rs`).

#[path = "build/genmsg.rs"]
#[allow(dead_code, unreachable_pub)]
mod genmsg;
#[path = "src/md5.rs"]
#[allow(dead_code, unreachable_pub)]
mod md5;

use std::path::Path;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("msg");
    println!("cargo:rerun-if-changed=msg");
    println!("cargo:rerun-if-changed=build/genmsg.rs");
    let mut registry = genmsg::Registry::new();
    let mut services = Vec::new();
    let mut packages: Vec<_> = std::fs::read_dir(&root)
        .expect("msg/ exists")
        .map(|e| e.expect("readable msg/").path())
        .collect();
    packages.sort();
    for pkg_dir in packages {
        let package = pkg_dir.file_name().unwrap().to_string_lossy().to_string();
        println!("cargo:rerun-if-changed={}", pkg_dir.display());
        let mut files: Vec<_> = std::fs::read_dir(&pkg_dir)
            .expect("package dir readable")
            .map(|e| e.expect("readable").path())
            .filter(|p| p.extension().is_some_and(|x| x == "msg" || x == "srv"))
            .collect();
        files.sort();
        for file in files {
            let name = file.file_stem().unwrap().to_string_lossy().to_string();
            let text = std::fs::read_to_string(&file)
                .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            if file.extension().is_some_and(|x| x == "srv") {
                let srv =
                    genmsg::parse_srv(&package, &name, &text).unwrap_or_else(|e| panic!("{e}"));
                registry.insert(srv.request.full_name(), srv.request.clone());
                registry.insert(srv.response.full_name(), srv.response.clone());
                services.push(srv);
            } else {
                let spec = genmsg::parse(&package, &name, &text).unwrap_or_else(|e| panic!("{e}"));
                registry.insert(spec.full_name(), spec);
            }
        }
    }
    let code =
        genmsg::generate(&registry, &services, &md5::md5_hex).unwrap_or_else(|e| panic!("{e}"));
    // A new file renamed over the old one, never a write into it: a target directory seeded
    // by hard links (cp -al) shares the old file's inode with other checkouts.
    let dir = Path::new(&std::env::var("OUT_DIR").unwrap()).to_path_buf();
    let tmp = dir.join("messages.rs.tmp");
    std::fs::write(&tmp, code).expect("OUT_DIR writable");
    std::fs::rename(&tmp, dir.join("messages.rs")).expect("OUT_DIR writable");
}
