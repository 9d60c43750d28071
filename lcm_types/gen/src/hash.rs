//! lcm-gen's fingerprint algorithm (`lcmgen/lcmgen.c` base hash, `lcmgen/emit_c.c` recursion).
//!
//! The arithmetic is signed 64-bit with an arithmetic right shift and signed characters, exactly
//! as the C generator computes it; neither the struct's name nor its package is hashed.

use std::collections::HashMap;

use crate::GenError;
use crate::ast::{Dim, Struct, TypeRef};

fn update(v: i64, c: i8) -> i64 {
    ((v << 8) ^ (v >> 55)).wrapping_add(i64::from(c))
}

fn update_str(mut v: i64, s: &str) -> i64 {
    // lcm-gen passes strlen() through a signed char.
    v = update(v, s.len() as i8);
    for b in s.bytes() {
        v = update(v, b as i8);
    }
    v
}

/// The struct's own hash `K_T`, before nested types are folded in.
pub fn base_hash(s: &Struct) -> u64 {
    let mut v: i64 = 0x1234_5678;
    for m in &s.members {
        v = update_str(v, &m.name);
        if let TypeRef::Primitive(p) = m.ty {
            v = update_str(v, p.lcm_name());
        }
        v = update(v, m.dims.len() as i8);
        for d in &m.dims {
            v = update(v, if matches!(d, Dim::Const(..)) { 0 } else { 1 });
            v = update_str(v, d.text());
        }
    }
    v as u64
}

/// Base hashes and fingerprints of a checked set of structs, by full name.
#[derive(Debug, Clone, Default)]
pub struct Fingerprints {
    /// `K_T` per struct.
    pub base: HashMap<String, u64>,
    /// The fingerprint written in front of a top-level message, per struct.
    pub fingerprint: HashMap<String, u64>,
}

impl Fingerprints {
    /// Checks the definitions (unique names, known nested types, dimensions naming an earlier
    /// integer member) and computes every fingerprint.
    pub fn compute(structs: &[Struct]) -> Result<Self, GenError> {
        let mut by_name: HashMap<String, &Struct> = HashMap::new();
        for s in structs {
            if by_name.insert(s.full_name(), s).is_some() {
                return Err(GenError::Semantic(format!(
                    "type {} defined twice",
                    s.full_name()
                )));
            }
        }
        for s in structs {
            check_struct(s, &by_name)?;
        }
        let mut out = Fingerprints::default();
        for s in structs {
            out.base.insert(s.full_name(), base_hash(s));
        }
        for s in structs {
            let fp = recursive(&s.full_name(), &by_name, &out.base, &mut Vec::new());
            out.fingerprint.insert(s.full_name(), fp);
        }
        Ok(out)
    }
}

fn recursive(
    name: &str,
    by_name: &HashMap<String, &Struct>,
    base: &HashMap<String, u64>,
    parents: &mut Vec<String>,
) -> u64 {
    if parents.iter().any(|p| p == name) {
        return 0;
    }
    let mut h = base[name];
    parents.push(name.to_string());
    for m in &by_name[name].members {
        if let TypeRef::Struct(n) = &m.ty {
            h = h.wrapping_add(recursive(n, by_name, base, parents));
        }
    }
    parents.pop();
    h.rotate_left(1)
}

fn check_struct(s: &Struct, by_name: &HashMap<String, &Struct>) -> Result<(), GenError> {
    let err = |m: String| Err(GenError::Semantic(format!("{}: {m}", s.full_name())));
    let mut seen: Vec<&str> = Vec::new();
    for m in &s.members {
        if seen.contains(&m.name.as_str()) || s.constants.iter().any(|c| c.name == m.name) {
            return err(format!("member {} declared twice", m.name));
        }
        if let TypeRef::Struct(n) = &m.ty
            && !by_name.contains_key(n)
        {
            return err(format!("member {} has unknown type {n}", m.name));
        }
        for d in &m.dims {
            if let Dim::Var(len) = d {
                let ok = s.members.iter().take_while(|x| x.name != m.name).any(|x| {
                    &x.name == len
                        && x.dims.is_empty()
                        && matches!(x.ty, TypeRef::Primitive(p) if p.is_integer())
                });
                if !ok {
                    return err(format!(
                        "array {} is sized by {len}, which is not an earlier scalar integer member",
                        m.name
                    ));
                }
            }
        }
        seen.push(&m.name);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::parse_file;

    fn prints(src: &str) -> Fingerprints {
        Fingerprints::compute(&parse_file("t.lcm", src).unwrap()).unwrap()
    }

    /// Reference values of the notes (§7.3/§7.4), checked there against lcm-gen 1.3.1 and 1.5.3.
    #[test]
    fn matches_lcm_gen_reference_values() {
        let p = prints("struct simple_t { int32_t a; }");
        assert_eq!(p.base["simple_t"], 0x6992dce02262360e);
        assert_eq!(p.fingerprint["simple_t"], 0xd325b9c044c46c1c);

        let p = prints(
            "package hrc; struct vec3_t { double x; double y; double z; }
             struct telemetry_t {
               int64_t utime; string source; boolean estop; int8_t mode; int16_t flags; int32_t seq;
               float speed_scale; byte raw[4]; vec3_t tcp_pos; int32_t njoints; double q[njoints];
               float wrench[2][3];
               const int8_t MODE_IDLE = 0, MODE_RUN = 1;
             }",
        );
        assert_eq!(p.base["hrc.vec3_t"], 0x573f2fdd2f76508f);
        assert_eq!(p.fingerprint["hrc.vec3_t"], 0xae7e5fba5eeca11e);
        assert_eq!(p.base["hrc.telemetry_t"], 0x0114a2a121c78c0d);
        assert_eq!(p.fingerprint["hrc.telemetry_t"], 0x5f2604b701685a57);

        let p = prints(
            "package cross_test; struct a { int32_t foo; int16_t bar; }
             struct b { int32_t baz; cross_test.a cross; }",
        );
        assert_eq!(p.base["cross_test.a"], 0x12ecdd1c714e3d0a);
        assert_eq!(p.fingerprint["cross_test.a"], 0x25d9ba38e29c7a14);
        assert_eq!(p.base["cross_test.b"], 0x57572d3ae19f2ed0);
        assert_eq!(p.fingerprint["cross_test.b"], 0xfa61cee7887751c8);

        let p = prints("package rec_test; struct node { int32_t count; node children[count]; }");
        assert_eq!(p.base["rec_test.node"], 0xac4115ebb89101a9);
        assert_eq!(p.fingerprint["rec_test.node"], 0x58822bd771220353);
    }

    #[test]
    fn rejects_inconsistent_definitions() {
        for src in [
            "struct s { double q[n]; int32_t n; }",
            "struct s { double n; double q[n]; }",
            "struct s { other_t o; }",
            "struct s { int8_t a; int8_t a; }",
        ] {
            let structs = parse_file("t.lcm", src).unwrap();
            assert!(Fingerprints::compute(&structs).is_err(), "{src}");
        }
    }
}
