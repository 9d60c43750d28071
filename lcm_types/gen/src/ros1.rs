//! Each LCM type as a ROS 1 message: its `.msg` text, the genmsg full definition (with the
//! nested types after `MSG:` lines) and md5sum, and a little-endian ROS 1 serialisation of the
//! same Rust struct. This is how serocs' LCM telemetry goes into an MCAP file on the `ros1`
//! profile (shared notes mcap.md §7 option a), so Foxglove decodes it like every other channel.
//!
//! Type mapping (one rule per LCM construct):
//!
//! | LCM | ROS 1 |
//! |---|---|
//! | `int8_t` … `int64_t`, `float`, `double` | `int8` … `int64`, `float32`, `float64` |
//! | `boolean`, `byte`, `string` | `bool`, `uint8`, `string` |
//! | `pkg.type_t` (nested) | `pkg/type_t`, defined after a `MSG: pkg/type_t` line |
//! | `T x[N]` | `T[N] x` (no count on the wire) |
//! | `T x[n]` | `T[] x` (u32 count on the wire); the length member `n` stays its own field |
//! | `T x[A][B]…` | flattened row-major: `T[A·B] x` when every dimension is constant, else `T[] x` |
//! | `const T NAME = v` | `T NAME=v` (constants are not serialised in either encoding) |
//!
//! The ROS type name is the LCM name with `/` for `.`: `serocs.plan_t` → `serocs/plan_t`.
//! Self-recursive types have no ROS 1 form (a ROS message cannot contain itself) and get none.

use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;

use crate::ast::{Dim, Primitive, Struct, TypeRef};
use crate::emit::Ctx;

#[path = "../../../ros1_msgs/src/md5.rs"]
#[allow(dead_code, unreachable_pub)]
mod md5;

/// 80 `=`: genmsg's separator between the definitions of a full text.
const SEPARATOR: &str =
    "================================================================================";

/// The ROS 1 form of one LCM struct.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ros1Schema {
    /// `pkg/type_t`.
    pub type_name: String,
    /// The struct's own `.msg` text (comments included, one line per member, ends in `\n`).
    pub text: String,
    /// genmsg's full text: `text`, then every nested type after 80 `=` and `MSG: pkg/type`.
    pub full_text: String,
    /// genmsg's md5sum of the type.
    pub md5sum: String,
}

/// The ROS 1 primitive spelling of an LCM primitive.
pub fn ros1_primitive(p: Primitive) -> &'static str {
    match p {
        Primitive::Int8 => "int8",
        Primitive::Int16 => "int16",
        Primitive::Int32 => "int32",
        Primitive::Int64 => "int64",
        Primitive::Float => "float32",
        Primitive::Double => "float64",
        Primitive::Boolean => "bool",
        Primitive::Byte => "uint8",
        Primitive::String => "string",
    }
}

/// `pkg.name` → `pkg/name`; a type without a package goes into package `lcm`.
pub fn ros1_type_name(lcm_full_name: &str) -> String {
    match lcm_full_name.rsplit_once('.') {
        Some((pkg, name)) => format!("{}/{name}", pkg.replace('.', "_")),
        None => format!("lcm/{lcm_full_name}"),
    }
}

/// The ROS array suffix of a member's dimensions: `""`, `[N]` (all constant, flattened) or `[]`.
pub fn array_suffix(dims: &[Dim]) -> String {
    if dims.is_empty() {
        return String::new();
    }
    let mut total = 1usize;
    for d in dims {
        match d {
            Dim::Const(n, _) => total = total.saturating_mul(*n),
            Dim::Var(_) => return "[]".into(),
        }
    }
    format!("[{total}]")
}

fn base_type(ty: &TypeRef) -> String {
    match ty {
        TypeRef::Primitive(p) => ros1_primitive(*p).into(),
        TypeRef::Struct(n) => ros1_type_name(n),
    }
}

/// Structs that reach themselves through their members (no ROS 1 form).
fn recursive(structs: &[Struct]) -> HashSet<String> {
    let by_name: HashMap<String, &Struct> = structs.iter().map(|s| (s.full_name(), s)).collect();
    fn reaches(
        by_name: &HashMap<String, &Struct>,
        from: &str,
        target: &str,
        seen: &mut HashSet<String>,
    ) -> bool {
        let Some(s) = by_name.get(from) else {
            return false;
        };
        for m in &s.members {
            if let TypeRef::Struct(n) = &m.ty {
                if n == target {
                    return true;
                }
                if seen.insert(n.clone()) && reaches(by_name, n, target, seen) {
                    return true;
                }
            }
        }
        false
    }
    let mut out = HashSet::new();
    for s in structs {
        let name = s.full_name();
        if reaches(&by_name, &name, &name, &mut HashSet::new()) {
            out.insert(name);
        }
    }
    // A type nesting a recursive one has no ROS form either.
    loop {
        let before = out.len();
        for s in structs {
            let uses_bad = s
                .members
                .iter()
                .any(|m| matches!(&m.ty, TypeRef::Struct(n) if out.contains(n)));
            if uses_bad {
                out.insert(s.full_name());
            }
        }
        if out.len() == before {
            return out;
        }
    }
}

fn own_text(s: &Struct) -> String {
    let mut out = String::new();
    for l in &s.doc {
        let _ = writeln!(out, "# {l}");
    }
    let _ = writeln!(
        out,
        "# LCM type {} (serialised here as ROS 1, little-endian).",
        s.full_name()
    );
    for c in &s.constants {
        for l in &c.doc {
            let _ = writeln!(out, "# {l}");
        }
        let _ = writeln!(out, "{} {}={}", ros1_primitive(c.ty), c.name, c.value);
    }
    for m in &s.members {
        for l in &m.doc {
            let _ = writeln!(out, "# {l}");
        }
        if m.dims.len() > 1 {
            let shape: Vec<&str> = m.dims.iter().map(Dim::text).collect();
            let _ = writeln!(out, "# Flattened row-major from [{}].", shape.join("]["));
        }
        let _ = writeln!(
            out,
            "{}{} {}",
            base_type(&m.ty),
            array_suffix(&m.dims),
            m.name
        );
    }
    out
}

fn dependencies(by_name: &HashMap<String, &Struct>, s: &Struct, out: &mut Vec<String>) {
    for m in &s.members {
        if let TypeRef::Struct(n) = &m.ty
            && !out.contains(n)
        {
            out.push(n.clone());
            if let Some(sub) = by_name.get(n) {
                dependencies(by_name, sub, out);
            }
        }
    }
}

fn md5_text(by_name: &HashMap<String, &Struct>, s: &Struct) -> String {
    let mut out = String::new();
    for c in &s.constants {
        let _ = writeln!(out, "{} {}={}", ros1_primitive(c.ty), c.name, c.value);
    }
    for m in &s.members {
        match &m.ty {
            TypeRef::Primitive(p) => {
                let _ = writeln!(
                    out,
                    "{}{} {}",
                    ros1_primitive(*p),
                    array_suffix(&m.dims),
                    m.name
                );
            }
            TypeRef::Struct(n) => {
                let _ = writeln!(
                    out,
                    "{} {}",
                    md5::md5_hex(md5_text(by_name, by_name[n]).as_bytes()),
                    m.name
                );
            }
        }
    }
    out.trim().to_string()
}

/// The ROS 1 schema of every struct that has one (all but self-recursive types), by LCM full
/// name. `structs` must have passed [`crate::Fingerprints::compute`] (names resolve).
pub fn schemas(structs: &[Struct]) -> HashMap<String, Ros1Schema> {
    let bad = recursive(structs);
    let by_name: HashMap<String, &Struct> = structs.iter().map(|s| (s.full_name(), s)).collect();
    let mut out = HashMap::new();
    for s in structs {
        let name = s.full_name();
        if bad.contains(&name) {
            continue;
        }
        let text = own_text(s);
        let mut full = text.clone();
        full.push('\n');
        let mut deps = Vec::new();
        dependencies(&by_name, s, &mut deps);
        for d in deps {
            full.push_str(SEPARATOR);
            full.push('\n');
            let _ = writeln!(full, "MSG: {}", ros1_type_name(&d));
            full.push_str(&own_text(by_name[&d]));
            full.push('\n');
        }
        full.pop();
        let md5sum = md5::md5_hex(md5_text(&by_name, s).as_bytes());
        out.insert(
            name.clone(),
            Ros1Schema {
                type_name: ros1_type_name(&name),
                text,
                full_text: full,
                md5sum,
            },
        );
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Code emission: `impl Ros1Message for T`.

/// Fewest ROS 1 bytes a value takes (strings 4, variable arrays 0): bounds allocation on decode.
fn ros1_min_size(ctx: &Ctx<'_>, ty: &TypeRef, dims: &[Dim]) -> usize {
    let mut count = 1usize;
    for d in dims {
        match d {
            Dim::Const(n, _) => count = count.saturating_mul(*n),
            Dim::Var(_) => return 0,
        }
    }
    let one = match ty {
        TypeRef::Primitive(Primitive::String) => 4,
        TypeRef::Primitive(p) => p.min_wire_size(),
        TypeRef::Struct(n) => ctx.by_name[n].members.iter().fold(0usize, |a, m| {
            a.saturating_add(ros1_min_size(ctx, &m.ty, &m.dims))
        }),
    };
    count.saturating_mul(one)
}

fn field_ident(name: &str) -> String {
    crate::emit::field_ident(name)
}

fn prim_method(p: Primitive) -> &'static str {
    match p {
        Primitive::Int8 => "i8",
        Primitive::Int16 => "i16",
        Primitive::Int32 => "i32",
        Primitive::Int64 => "i64",
        Primitive::Float => "f32",
        Primitive::Double => "f64",
        Primitive::Boolean => "bool",
        Primitive::Byte => "u8",
        Primitive::String => "string",
    }
}

/// Emits the encoding of one element: `expr` is a place (`self.x`) or, when `is_ref`, a
/// reference (a loop variable).
fn encode_element(
    out: &mut String,
    ctx: &Ctx<'_>,
    (expr, is_ref): (&str, bool),
    ty: &TypeRef,
    field: &str,
    ind: &str,
) {
    let rt = ctx.rt;
    let by_ref = if is_ref {
        expr.to_string()
    } else {
        format!("&{expr}")
    };
    match ty {
        TypeRef::Primitive(Primitive::String) => {
            let _ = writeln!(out, "{ind}w.string({field:?}, {by_ref})?;");
        }
        TypeRef::Primitive(p) => {
            let value = if is_ref {
                format!("*{expr}")
            } else {
                expr.to_string()
            };
            let _ = writeln!(out, "{ind}w.{}({value});", prim_method(*p));
        }
        TypeRef::Struct(_) => {
            let _ = writeln!(
                out,
                "{ind}{rt}::Ros1Message::ros1_encode_body({by_ref}, w)?;"
            );
        }
    }
}

/// Emits nested loops over the dimensions of `expr` (a place, or a reference when `is_ref`),
/// checking each variable dimension against its length, writing the innermost elements.
fn encode_dims(
    out: &mut String,
    ctx: &Ctx<'_>,
    (expr, is_ref): (&str, bool),
    ty: &TypeRef,
    (dims, level): (&[Dim], usize),
    field: &str,
    ind: &str,
) {
    let Some(d) = dims.first() else {
        encode_element(out, ctx, (expr, is_ref), ty, field, ind);
        return;
    };
    if let Dim::Var(len) = d {
        let _ = writeln!(
            out,
            "{ind}w.check_len({field:?}, i64::from(self.{}), {expr}.len())?;",
            field_ident(len)
        );
    }
    let var = format!("e{level}");
    let _ = writeln!(out, "{ind}for {var} in {expr}.iter() {{");
    encode_dims(
        out,
        ctx,
        (&var, true),
        ty,
        (&dims[1..], level + 1),
        field,
        &format!("{ind}    "),
    );
    let _ = writeln!(out, "{ind}}}");
}

fn decode_element(ctx: &Ctx<'_>, ty: &TypeRef, field: &str) -> String {
    let rt = ctx.rt;
    match ty {
        TypeRef::Primitive(p) => format!("r.{}({field:?})?", prim_method(*p)),
        TypeRef::Struct(n) => format!(
            "<{} as {rt}::Ros1Message>::ros1_decode_body(r)?",
            ctx.struct_path(n)
        ),
    }
}

fn decode_dims(ctx: &Ctx<'_>, ty: &TypeRef, dims: &[Dim], level: usize, field: &str) -> String {
    match dims.first() {
        None => decode_element(ctx, ty, field),
        Some(Dim::Const(..)) => {
            let inner = decode_dims(ctx, ty, &dims[1..], level + 1, field);
            let t = ctx.rust_type(ty, dims);
            let default = ctx.default_expr(ty, dims);
            format!(
                "{{ let mut a{level}: {t} = {default}; for s{level} in a{level}.iter_mut() {{ *s{level} = {inner}; }} a{level} }}"
            )
        }
        Some(Dim::Var(len)) => {
            let inner = decode_dims(ctx, ty, &dims[1..], level + 1, field);
            let min = ros1_min_size(ctx, ty, &dims[1..]);
            format!(
                "{{ let n{level} = r.array_len({field:?}, i64::from(m_{len}), {min})?; \
                 let mut v{level} = ::std::vec::Vec::with_capacity(n{level}); \
                 for _ in 0..n{level} {{ v{level}.push({inner}); }} v{level} }}"
            )
        }
    }
}

/// The element count of a member's dimensions as a `Result<usize, _>`-returning expression
/// list: constants as numbers, variable ones through `dim` (negative lengths are errors).
fn count_terms(dims: &[Dim], prefix: &str, is_encode: bool, field: &str) -> Vec<String> {
    dims.iter()
        .map(|d| match d {
            Dim::Const(n, _) => format!("{n}usize"),
            Dim::Var(len) => {
                let v = if is_encode {
                    format!("self.{}", field_ident(len))
                } else {
                    format!("m_{len}")
                };
                format!("{prefix}.dim({field:?}, i64::from({v}))?")
            }
        })
        .collect()
}

/// Emits `impl Ros1Message` for `s`.
pub(crate) fn emit_impl(out: &mut String, ctx: &Ctx<'_>, s: &Struct, schema: &Ros1Schema) {
    let rt = ctx.rt;
    let full = s.full_name();
    let name = crate::emit::rust_type_name(&s.name);
    let _ = writeln!(out, "impl {rt}::Ros1Message for {name} {{");
    let _ = writeln!(
        out,
        "    const ROS1_TYPE: &'static str = {:?};",
        schema.type_name
    );
    let _ = writeln!(
        out,
        "    const ROS1_MD5SUM: &'static str = {:?};",
        schema.md5sum
    );
    let _ = writeln!(
        out,
        "    const ROS1_DEFINITION: &'static str = {:?};",
        schema.full_text
    );

    let _ = writeln!(
        out,
        "    fn ros1_encode_body(&self, w: &mut {rt}::Ros1Writer<'_>) -> ::std::result::Result<(), {rt}::EncodeError> {{"
    );
    for m in &s.members {
        let field = format!("{full}.{}", m.name);
        let place = format!("self.{}", field_ident(&m.name));
        let ind = "        ";
        if m.dims.is_empty() {
            encode_element(out, ctx, (&place, false), &m.ty, &field, ind);
            continue;
        }
        if m.dims.iter().any(|d| matches!(d, Dim::Var(_))) {
            let terms = count_terms(&m.dims, "w", true, &field);
            let _ = writeln!(out, "{ind}{{");
            let _ = writeln!(out, "{ind}    let mut n: usize = 1;");
            for t in terms {
                let _ = writeln!(out, "{ind}    n = w.product({field:?}, n, {t})?;");
            }
            let _ = writeln!(out, "{ind}    w.count({field:?}, n)?;");
            let _ = writeln!(out, "{ind}}}");
        }
        encode_dims(out, ctx, (&place, false), &m.ty, (&m.dims, 0), &field, ind);
    }
    let _ = writeln!(out, "        ::std::result::Result::Ok(())\n    }}");

    let _ = writeln!(
        out,
        "    fn ros1_decode_body(r: &mut {rt}::Ros1Reader<'_>) -> ::std::result::Result<Self, {rt}::DecodeError> {{"
    );
    for m in &s.members {
        let field = format!("{full}.{}", m.name);
        if m.dims.iter().any(|d| matches!(d, Dim::Var(_))) {
            let terms = count_terms(&m.dims, "r", false, &field);
            let _ = writeln!(out, "        {{");
            let _ = writeln!(out, "            let mut n: usize = 1;");
            for t in terms {
                let _ = writeln!(out, "            n = r.product({field:?}, n, {t})?;");
            }
            let _ = writeln!(out, "            r.expect_count({field:?}, n)?;");
            let _ = writeln!(out, "        }}");
        }
        let e = decode_dims(ctx, &m.ty, &m.dims, 0, &field);
        let _ = writeln!(out, "        let m_{} = {e};", m.name);
    }
    let _ = writeln!(out, "        ::std::result::Result::Ok(Self {{");
    for m in &s.members {
        let _ = writeln!(out, "            {}: m_{},", field_ident(&m.name), m.name);
    }
    let _ = writeln!(out, "        }})\n    }}\n}}\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Vec<Struct> {
        crate::parse_file("t.lcm", text).unwrap()
    }

    #[test]
    fn a_single_int_has_genmsg_md5_of_its_text() {
        // genmsg: md5("int32 a") for a message `int32 a`.
        let s = schemas(&parse("package p; struct simple_t { int32_t a; }"));
        let sc = &s["p.simple_t"];
        assert_eq!(sc.type_name, "p/simple_t");
        assert_eq!(sc.md5sum, md5::md5_hex(b"int32 a"));
        assert!(sc.full_text.ends_with("\nint32 a\n"), "{}", sc.full_text);
    }

    #[test]
    fn nested_arrays_flatten_and_recursion_is_skipped() {
        let structs = parse(
            "package q;\nstruct v_t { double x; }\nstruct m_t { int32_t n; v_t p[n]; float g[2][3]; byte b[n][2]; const int8_t K = 3; }\nstruct r_t { int32_t n; r_t c[n]; }\nstruct u_t { r_t r; }",
        );
        let s = schemas(&structs);
        assert!(!s.contains_key("q.r_t") && !s.contains_key("q.u_t"));
        let m = &s["q.m_t"];
        assert!(m.text.contains("\nint32 n\n"), "{}", m.text);
        assert!(m.text.contains("\nq/v_t[] p\n"), "{}", m.text);
        assert!(m.text.contains("\nfloat32[6] g\n"), "{}", m.text);
        assert!(m.text.contains("\nuint8[] b\n"), "{}", m.text);
        assert!(m.text.contains("\nint8 K=3\n"), "{}", m.text);
        assert!(
            m.full_text
                .contains(&format!("\n{SEPARATOR}\nMSG: q/v_t\n")),
            "{}",
            m.full_text
        );
        let v = md5::md5_hex(b"float64 x");
        assert_eq!(
            m.md5sum,
            md5::md5_hex(format!("int8 K=3\nint32 n\n{v} p\nfloat32[6] g\nuint8[] b").as_bytes())
        );
    }
}
