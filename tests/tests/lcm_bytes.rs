//! Byte-exactness: each serocs message, encoded by serocs, equals the same message encoded by
//! lcm-gen's generated Python (PyPI lcm 1.5.3), and lcm-gen's generated C (Debian 1.3.1) decodes
//! it and re-encodes the very same bytes.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::process::Command;

mod lcm_support;
use lcm_support::*;

fn hex(b: &[u8]) -> String {
    b.iter().fold(String::new(), |mut s, x| {
        let _ = write!(s, "{x:02x}");
        s
    })
}

#[test]
fn serocs_encoding_equals_lcm_gen_python_encoding() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let py = gen_python(dir.path());
    let script = format!("{PY_PLAN}\n{PY_SAMPLES}");
    let out = run(Command::new(python)
        .arg("-c")
        .arg(script)
        .env("PYTHONPATH", &py));
    let theirs: BTreeMap<String, String> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let (n, h) = l.split_once(' ').unwrap();
            (n.to_string(), h.to_string())
        })
        .collect();
    let ours: BTreeMap<String, String> = samples()
        .into_iter()
        .map(|(n, b)| (n.to_string(), hex(&b)))
        .collect();
    assert_eq!(ours.len(), lcm_files().len());
    for (name, bytes) in &ours {
        assert_eq!(
            Some(bytes),
            theirs.get(name),
            "{name}: serocs vs lcm-gen Python"
        );
    }
}

#[test]
fn lcm_gen_c_decodes_and_reencodes_serocs_bytes_identically() {
    let Some(lcm_gen) = serocs_tests::require_peer("lcm-gen") else {
        return;
    };
    let Some(cc) = serocs_tests::require_peer("gcc") else {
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
    let samples = samples();
    let mut prog = String::from("#include <stdio.h>\n#include <stdlib.h>\n");
    for (name, _) in &samples {
        let _ = writeln!(prog, "#include \"serocs_{name}.h\"");
    }
    prog.push_str(
        "static unsigned char buf[1 << 20], out[1 << 20];\n\
         static long slurp(const char *p) { FILE *f = fopen(p, \"rb\"); if (!f) exit(2);\n\
           long n = (long)fread(buf, 1, sizeof buf, f); fclose(f); return n; }\n\
         static void dump(const char *name, int n) { printf(\"%s \", name);\n\
           for (int i = 0; i < n; i++) printf(\"%02x\", out[i]); printf(\"\\n\"); }\n\
         int main(int argc, char **argv) { (void)argc; char path[4096];\n",
    );
    for (name, _) in &samples {
        let _ = write!(
            prog,
            "  {{ serocs_{name} m; snprintf(path, sizeof path, \"%s/{name}.bin\", argv[1]); long n = slurp(path);\n\
             if (serocs_{name}_decode(buf, 0, (int)n, &m) != n) {{ printf(\"{name} DECODE_FAILED\\n\"); return 1; }}\n\
             int k = serocs_{name}_encode(out, 0, sizeof out, &m); dump(\"{name}\", k);\n\
             serocs_{name}_decode_cleanup(&m); }}\n"
        );
    }
    prog.push_str("  return 0; }\n");
    let main_c = dir.path().join("main.c");
    std::fs::write(&main_c, prog).unwrap();
    for (name, bytes) in &samples {
        std::fs::write(dir.path().join(format!("{name}.bin")), bytes).unwrap();
    }
    let exe = dir.path().join("reencode");
    let mut cmd = Command::new(cc);
    cmd.arg("-O1")
        .arg("-o")
        .arg(&exe)
        .arg(&main_c)
        .arg("-I")
        .arg(&c);
    for (name, _) in &samples {
        cmd.arg(c.join(format!("serocs_{name}.c")));
    }
    run(cmd.arg("-llcm"));
    let out = run(Command::new(&exe).arg(dir.path()));
    let theirs: BTreeMap<String, String> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let (n, h) = l.split_once(' ').unwrap();
            (n.to_string(), h.to_string())
        })
        .collect();
    for (name, bytes) in &samples {
        assert_eq!(
            theirs.get(*name),
            Some(&hex(bytes)),
            "{name}: C re-encoding differs"
        );
    }
}
