//! Emits the Rust code of a set of checked LCM structs.
//!
//! Each struct becomes a plain Rust struct (`human_observation_t` → `HumanObservation`) whose
//! fields keep the LCM member names, including the length members of variable arrays (as in
//! lcm-gen's C and Python output), plus an implementation of the runtime's `LcmType` trait.
//! Arrays map to `[T; N]` for constant dimensions and `Vec<T>` for variable ones, outermost
//! first. Each package becomes a module (`serocs` → `pub mod serocs`).

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;

use crate::ast::{Dim, Primitive, Struct, TypeRef};
use crate::hash::Fingerprints;

/// The Rust name of an LCM struct name: `_t` dropped, then CamelCase.
pub fn rust_type_name(lcm_name: &str) -> String {
    let base = lcm_name.strip_suffix("_t").unwrap_or(lcm_name);
    let mut out = String::new();
    for part in base.split('_').filter(|p| !p.is_empty()) {
        let mut cs = part.chars();
        if let Some(c) = cs.next() {
            out.extend(c.to_uppercase());
            out.push_str(cs.as_str());
        }
    }
    if out.is_empty() { "T".into() } else { out }
}

const KEYWORDS: &[&str] = &[
    "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn", "for",
    "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return",
    "static", "struct", "trait", "true", "type", "unsafe", "use", "where", "while", "async",
    "await", "dyn", "abstract", "become", "box", "do", "final", "macro", "override", "priv",
    "typeof", "unsized", "virtual", "yield", "try", "gen",
];

pub(crate) fn field_ident(name: &str) -> String {
    if KEYWORDS.contains(&name) {
        format!("r#{name}")
    } else {
        name.to_string()
    }
}

fn prim_rust(p: Primitive) -> &'static str {
    match p {
        Primitive::Int8 => "i8",
        Primitive::Int16 => "i16",
        Primitive::Int32 => "i32",
        Primitive::Int64 => "i64",
        Primitive::Float => "f32",
        Primitive::Double => "f64",
        Primitive::Boolean => "bool",
        Primitive::Byte => "u8",
        Primitive::String => "::std::string::String",
    }
}

fn prim_default(p: Primitive) -> &'static str {
    match p {
        Primitive::Int8 => "0i8",
        Primitive::Int16 => "0i16",
        Primitive::Int32 => "0i32",
        Primitive::Int64 => "0i64",
        Primitive::Float => "0f32",
        Primitive::Double => "0f64",
        Primitive::Boolean => "false",
        Primitive::Byte => "0u8",
        Primitive::String => "::std::string::String::new()",
    }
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

pub(crate) struct Ctx<'a> {
    pub(crate) rt: &'a str,
    pub(crate) package: &'a str,
    pub(crate) by_name: HashMap<String, &'a Struct>,
}

impl Ctx<'_> {
    /// The Rust path of a struct type as seen from inside `self.package`'s module.
    pub(crate) fn struct_path(&self, full: &str) -> String {
        let s = self.by_name[full];
        let name = rust_type_name(&s.name);
        if s.package == self.package {
            return name;
        }
        let depth = if self.package.is_empty() {
            0
        } else {
            self.package.split('.').count()
        };
        let mut p = "super::".repeat(depth);
        for seg in s.package.split('.').filter(|x| !x.is_empty()) {
            p.push_str(seg);
            p.push_str("::");
        }
        p + &name
    }

    fn base_type(&self, ty: &TypeRef) -> String {
        match ty {
            TypeRef::Primitive(p) => prim_rust(*p).into(),
            TypeRef::Struct(n) => self.struct_path(n),
        }
    }

    pub(crate) fn rust_type(&self, ty: &TypeRef, dims: &[Dim]) -> String {
        let mut t = self.base_type(ty);
        for d in dims.iter().rev() {
            t = match d {
                Dim::Const(n, _) => format!("[{t}; {n}]"),
                Dim::Var(_) => format!("::std::vec::Vec<{t}>"),
            };
        }
        t
    }

    pub(crate) fn default_expr(&self, ty: &TypeRef, dims: &[Dim]) -> String {
        match dims.first() {
            None => match ty {
                TypeRef::Primitive(p) => prim_default(*p).into(),
                TypeRef::Struct(n) => format!(
                    "<{} as ::std::default::Default>::default()",
                    self.struct_path(n)
                ),
            },
            Some(Dim::Const(..)) => {
                format!(
                    "::std::array::from_fn(|_| {})",
                    self.default_expr(ty, &dims[1..])
                )
            }
            Some(Dim::Var(_)) => "::std::vec::Vec::new()".into(),
        }
    }

    /// The fewest wire bytes a value of this type can take (0 when a variable dimension may be 0).
    fn min_size(&self, ty: &TypeRef, dims: &[Dim], stack: &mut Vec<String>) -> usize {
        let mut count = 1usize;
        for d in dims {
            match d {
                Dim::Const(n, _) => count = count.saturating_mul(*n),
                Dim::Var(_) => return 0,
            }
        }
        let one = match ty {
            TypeRef::Primitive(p) => p.min_wire_size(),
            TypeRef::Struct(n) => {
                if stack.contains(n) {
                    0
                } else {
                    stack.push(n.clone());
                    let s = self.by_name[n];
                    let total = s.members.iter().fold(0usize, |acc, m| {
                        acc.saturating_add(self.min_size(&m.ty, &m.dims, stack))
                    });
                    stack.pop();
                    total
                }
            }
        };
        count.saturating_mul(one)
    }
}

fn push_doc(out: &mut String, indent: &str, doc: &[String], fallback: &str) {
    if doc.is_empty() {
        let _ = writeln!(out, "{indent}/// {fallback}");
    } else {
        for l in doc {
            let _ = writeln!(out, "{indent}/// {l}");
        }
    }
}

/// Emits all structs, one module per package. `runtime_path` names the runtime crate. Every
/// struct with a ROS 1 form (see [`crate::ros1`]) also gets its `Ros1Message` impl.
pub fn emit_rust(structs: &[Struct], prints: &Fingerprints, runtime_path: &str) -> String {
    let ros1 = crate::ros1::schemas(structs);
    let by_name: HashMap<String, &Struct> = structs.iter().map(|s| (s.full_name(), s)).collect();
    let mut packages: BTreeMap<&str, Vec<&Struct>> = BTreeMap::new();
    for s in structs {
        packages.entry(s.package.as_str()).or_default().push(s);
    }
    let mut out = String::from("// @generated by serocs-lcm-gen from .lcm files. Do not edit.\n");
    for (package, list) in packages {
        let ctx = Ctx {
            rt: runtime_path,
            package,
            by_name: by_name.clone(),
        };
        let mut body = String::new();
        for s in list {
            emit_struct(&mut body, &ctx, s, prints);
            if let Some(schema) = ros1.get(&s.full_name()) {
                crate::ros1::emit_impl(&mut body, &ctx, s, schema);
            }
        }
        let segs: Vec<&str> = package.split('.').filter(|x| !x.is_empty()).collect();
        let mut text = body;
        for (i, seg) in segs.iter().enumerate().rev() {
            let doc = if i + 1 == segs.len() {
                format!("LCM package `{package}`.")
            } else {
                format!("LCM packages under `{seg}`.")
            };
            text = format!("/// {doc}\npub mod {seg} {{\n{text}}}\n");
        }
        out.push_str(&text);
    }
    out
}

fn emit_struct(out: &mut String, ctx: &Ctx<'_>, s: &Struct, prints: &Fingerprints) {
    let full = s.full_name();
    let name = rust_type_name(&s.name);
    let rt = ctx.rt;
    push_doc(out, "", &s.doc, &format!("The LCM type `{full}`."));
    let _ = writeln!(
        out,
        "///\n/// LCM type `{full}`, fingerprint `{:#018x}`.",
        prints.fingerprint[&full]
    );
    let _ = writeln!(
        out,
        "#[derive(Debug, Clone, PartialEq)]\npub struct {name} {{"
    );
    for m in &s.members {
        push_doc(out, "    ", &m.doc, &format!("Member `{}`.", m.name));
        let _ = writeln!(
            out,
            "    pub {}: {},",
            field_ident(&m.name),
            ctx.rust_type(&m.ty, &m.dims)
        );
    }
    let _ = writeln!(out, "}}\n");

    if !s.constants.is_empty() {
        let _ = writeln!(out, "impl {name} {{");
        for c in &s.constants {
            push_doc(
                out,
                "    ",
                &c.doc,
                &format!("Constant `{}` of `{full}`.", c.name),
            );
            let ty = prim_rust(c.ty);
            let value = if matches!(c.ty, Primitive::Float | Primitive::Double) {
                // A suffixed literal (`1000.0_f64`, `1_f64`) rather than a cast, which clippy
                // flags as unnecessary in every crate that includes the generated code.
                if c.value.chars().all(|ch| "0123456789.-+eE".contains(ch)) {
                    format!("{}_{ty}", c.value)
                } else {
                    format!("{} as {ty}", c.value)
                }
            } else {
                c.value.clone()
            };
            let _ = writeln!(out, "    pub const {}: {ty} = {value};", c.name);
        }
        let _ = writeln!(out, "}}\n");
    }

    let _ = writeln!(
        out,
        "#[allow(clippy::derivable_impls)]\nimpl ::std::default::Default for {name} {{\n    fn default() -> Self {{\n        Self {{"
    );
    for m in &s.members {
        let _ = writeln!(
            out,
            "            {}: {},",
            field_ident(&m.name),
            ctx.default_expr(&m.ty, &m.dims)
        );
    }
    let _ = writeln!(out, "        }}\n    }}\n}}\n");

    let min_body = ctx.min_size(&TypeRef::Struct(full.clone()), &[], &mut Vec::new());
    let _ = writeln!(out, "impl {rt}::LcmType for {name} {{");
    let _ = writeln!(out, "    const TYPE_NAME: &'static str = {full:?};");
    let _ = writeln!(
        out,
        "    const BASE_HASH: u64 = {:#018x};",
        prints.base[&full]
    );
    let _ = writeln!(
        out,
        "    const FINGERPRINT: u64 = {:#018x};",
        prints.fingerprint[&full]
    );
    let _ = writeln!(out, "    const MIN_BODY_SIZE: usize = {min_body};");

    // encode_body
    let _ = writeln!(
        out,
        "    fn encode_body(&self, w: &mut {rt}::Writer<'_>) -> ::std::result::Result<(), {rt}::EncodeError> {{"
    );
    for m in &s.members {
        let field = format!("{full}.{}", m.name);
        let mut code = String::new();
        emit_encode(
            &mut code,
            ctx,
            &format!("&self.{}", field_ident(&m.name)),
            &m.ty,
            &m.dims,
            0,
            &field,
            "        ",
        );
        out.push_str(&code);
    }
    let _ = writeln!(out, "        ::std::result::Result::Ok(())\n    }}");

    // body_size
    // Members of static size are summed here; the rest are expressions.
    let mut fixed = 0usize;
    let mut terms = Vec::new();
    for m in &s.members {
        match static_size(&m.ty, &m.dims) {
            Some(n) => fixed += n,
            None => terms.push(size_expr(
                ctx,
                &format!("self.{}", field_ident(&m.name)),
                false,
                &m.ty,
                &m.dims,
                0,
            )),
        }
    }
    if fixed > 0 || terms.is_empty() {
        terms.insert(0, fixed.to_string());
    }
    let _ = writeln!(
        out,
        "    fn body_size(&self) -> usize {{\n        {}\n    }}",
        terms.join("\n            + ")
    );

    // decode_body
    let _ = writeln!(
        out,
        "    fn decode_body(r: &mut {rt}::Reader<'_>) -> ::std::result::Result<Self, {rt}::DecodeError> {{"
    );
    for m in &s.members {
        let field = format!("{full}.{}", m.name);
        let e = decode_expr(ctx, &m.ty, &m.dims, 0, &field);
        let _ = writeln!(out, "        let m_{} = {e};", m.name);
    }
    let _ = writeln!(out, "        ::std::result::Result::Ok(Self {{");
    for m in &s.members {
        let _ = writeln!(out, "            {}: m_{},", field_ident(&m.name), m.name);
    }
    let _ = writeln!(out, "        }})\n    }}\n}}\n");
}

#[allow(clippy::too_many_arguments)]
fn emit_encode(
    out: &mut String,
    ctx: &Ctx<'_>,
    expr: &str,
    ty: &TypeRef,
    dims: &[Dim],
    level: usize,
    field: &str,
    indent: &str,
) {
    match dims.first() {
        None => match ty {
            TypeRef::Primitive(Primitive::String) => {
                let _ = writeln!(out, "{indent}w.string({field:?}, {expr})?;");
            }
            TypeRef::Primitive(p) => {
                let value = match expr.strip_prefix('&') {
                    Some(place) => place.to_string(),
                    None => format!("*{expr}"),
                };
                let _ = writeln!(out, "{indent}w.{}({value});", prim_method(*p));
            }
            TypeRef::Struct(_) => {
                let _ = writeln!(
                    out,
                    "{indent}{rt}::LcmType::encode_body({expr}, w)?;",
                    rt = ctx.rt
                );
            }
        },
        Some(d) if dims.len() == 1 && is_bulk(ty) => {
            let place = match expr.strip_prefix('&') {
                Some(p) => format!("&{p}"),
                None => expr.to_string(),
            };
            if let Dim::Var(len) = d {
                let _ = writeln!(
                    out,
                    "{indent}w.check_len({field:?}, i64::from(self.{}), {}.len())?;",
                    field_ident(len),
                    expr.trim_start_matches('&')
                );
            }
            let TypeRef::Primitive(p) = ty else { return };
            let _ = writeln!(out, "{indent}w.{}_slice({place});", prim_method(*p));
        }
        Some(d) => {
            if let Dim::Var(len) = d {
                let _ = writeln!(
                    out,
                    "{indent}w.check_len({field:?}, i64::from(self.{}), {}.len())?;",
                    field_ident(len),
                    expr.trim_start_matches('&')
                );
            }
            let var = format!("e{level}");
            let _ = writeln!(
                out,
                "{indent}for {var} in {}.iter() {{",
                expr.trim_start_matches('&')
            );
            emit_encode(
                out,
                ctx,
                &var,
                ty,
                &dims[1..],
                level + 1,
                field,
                &format!("{indent}    "),
            );
            let _ = writeln!(out, "{indent}}}");
        }
    }
}

/// The wire size of a primitive member without variable dimensions, known at generation time.
fn static_size(ty: &TypeRef, dims: &[Dim]) -> Option<usize> {
    let TypeRef::Primitive(p) = ty else {
        return None;
    };
    if *p == Primitive::String {
        return None;
    }
    dims.iter().try_fold(p.min_wire_size(), |acc, d| match d {
        Dim::Const(n, _) => acc.checked_mul(*n),
        Dim::Var(_) => None,
    })
}

/// A usize expression for the wire size of a member. `place` is a place expression (`self.x`)
/// when `is_ref` is false, or an expression of reference type (`e0`) when it is true.
fn size_expr(
    ctx: &Ctx<'_>,
    place: &str,
    is_ref: bool,
    ty: &TypeRef,
    dims: &[Dim],
    level: usize,
) -> String {
    let fixed_elem = match ty {
        TypeRef::Primitive(Primitive::String) | TypeRef::Struct(_) => None,
        TypeRef::Primitive(p) => Some(p.min_wire_size()),
    };
    match dims.first() {
        None => match ty {
            TypeRef::Primitive(Primitive::String) => format!("5 + {place}.len()"),
            TypeRef::Primitive(p) => p.min_wire_size().to_string(),
            TypeRef::Struct(_) => {
                let r = if is_ref {
                    place.to_string()
                } else {
                    format!("&{place}")
                };
                format!("{}::LcmType::body_size({r})", ctx.rt)
            }
        },
        Some(_) if dims.len() == 1 && fixed_elem.is_some() => {
            format!("{place}.len() * {}", fixed_elem.unwrap_or(0))
        }
        Some(_) => {
            let var = format!("e{level}");
            let inner = size_expr(ctx, &var, true, ty, &dims[1..], level + 1);
            format!("{place}.iter().map(|{var}| -> usize {{ {inner} }}).sum::<usize>()")
        }
    }
}

/// Whether an innermost array of this type is read and written in one bulk call.
fn is_bulk(ty: &TypeRef) -> bool {
    matches!(ty, TypeRef::Primitive(p) if *p != Primitive::String)
}

fn decode_expr(ctx: &Ctx<'_>, ty: &TypeRef, dims: &[Dim], level: usize, field: &str) -> String {
    let rt = ctx.rt;
    if dims.len() == 1
        && let TypeRef::Primitive(p) = ty
        && is_bulk(ty)
    {
        let m = prim_method(*p);
        return match &dims[0] {
            Dim::Const(n, _) => format!("r.{m}_array::<{n}>({field:?})?"),
            Dim::Var(len) => format!(
                "{{ let n{level} = r.array_len({field:?}, i64::from(m_{len}), {})?; r.{m}_vec({field:?}, n{level})? }}",
                p.min_wire_size()
            ),
        };
    }
    match dims.first() {
        None => match ty {
            TypeRef::Primitive(p) => format!("r.{}({field:?})?", prim_method(*p)),
            TypeRef::Struct(n) => {
                format!(
                    "r.nested({field:?}, <{} as {rt}::LcmType>::decode_body)?",
                    ctx.struct_path(n)
                )
            }
        },
        Some(Dim::Const(..)) => {
            let inner = decode_expr(ctx, ty, &dims[1..], level + 1, field);
            let t = ctx.rust_type(ty, dims);
            let default = ctx.default_expr(ty, dims);
            format!(
                "{{ let mut a{level}: {t} = {default}; for s{level} in a{level}.iter_mut() {{ *s{level} = {inner}; }} a{level} }}"
            )
        }
        Some(Dim::Var(len)) => {
            let inner = decode_expr(ctx, ty, &dims[1..], level + 1, field);
            let min = ctx.min_size(ty, &dims[1..], &mut Vec::new());
            format!(
                "{{ let n{level} = r.array_len({field:?}, i64::from(m_{len}), {min})?; \
                 let mut v{level} = ::std::vec::Vec::with_capacity(n{level}); \
                 for _ in 0..n{level} {{ v{level}.push({inner}); }} v{level} }}"
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_rust_conventions() {
        assert_eq!(rust_type_name("human_observation_t"), "HumanObservation");
        assert_eq!(rust_type_name("vec3_t"), "Vec3");
        assert_eq!(rust_type_name("node"), "Node");
        assert_eq!(field_ident("type"), "r#type");
    }
}
