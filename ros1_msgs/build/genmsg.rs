//! The genmsg algorithm (ros/genmsg `msg_loader.py` and `gentools.py`) re-implemented for the
//! build script: parse `.msg` text, resolve types, compute the md5 text / md5sum and the full
//! `message_definition`, and emit Rust types with ROS 1 serialisation. Services (`.srv`,
//! genmsg `load_srv_from_string`) become a `<Name>Request` and a `<Name>Response` message
//! plus a marker type carrying the service md5sum.

use std::collections::BTreeMap;
use std::fmt::Write as _;

const BUILTINS: [&str; 17] = [
    "bool",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "float32",
    "float64",
    "string",
    "time",
    "duration",
    "char",
    "byte",
    "Header_never",
];

fn is_builtin(base: &str) -> bool {
    BUILTINS[..16].contains(&base)
}

/// Array suffix of a field type.
#[derive(Debug, Clone, PartialEq)]
pub enum Array {
    /// A single value.
    None,
    /// `T[]`: u32 count then the elements.
    Variable,
    /// `T[N]`: N elements, no count.
    Fixed(usize),
}

/// One field: its resolved type as genmsg writes it (with array suffix), base type, name.
#[derive(Debug, Clone)]
pub struct Field {
    pub type_text: String,
    pub base: String,
    pub array: Array,
    pub name: String,
    pub comment: String,
}

/// One constant: `type name=value` with genmsg's value text.
#[derive(Debug, Clone)]
pub struct Constant {
    pub type_name: String,
    pub name: String,
    pub value: String,
    pub comment: String,
}

/// A parsed message specification.
#[derive(Debug, Clone)]
pub struct Spec {
    pub package: String,
    pub name: String,
    pub text: String,
    pub constants: Vec<Constant>,
    pub fields: Vec<Field>,
}

impl Spec {
    pub fn full_name(&self) -> String {
        format!("{}/{}", self.package, self.name)
    }
}

fn strip_comment(line: &str) -> &str {
    line.split('#').next().unwrap_or("").trim()
}

fn comment_of(line: &str) -> String {
    line.split_once('#')
        .map(|(_, c)| c.trim_start_matches('#').trim().to_string())
        .unwrap_or_default()
}

fn split_array(type_text: &str) -> Result<(String, Array), String> {
    match type_text.find('[') {
        None => Ok((type_text.to_string(), Array::None)),
        Some(i) => {
            let inner = type_text[i + 1..]
                .strip_suffix(']')
                .ok_or_else(|| format!("bad array type {type_text:?}"))?;
            let array = if inner.is_empty() {
                Array::Variable
            } else {
                Array::Fixed(
                    inner
                        .parse()
                        .map_err(|_| format!("bad array size {type_text:?}"))?,
                )
            };
            Ok((type_text[..i].to_string(), array))
        }
    }
}

/// Parses `.msg` text the way genmsg's `load_msg_from_string` does.
pub fn parse(package: &str, name: &str, text: &str) -> Result<Spec, String> {
    let mut constants = Vec::new();
    let mut fields = Vec::new();
    for raw in text.split('\n') {
        let clean = strip_comment(raw);
        if clean.is_empty() {
            continue;
        }
        let words: Vec<&str> = clean
            .split(' ')
            .map(str::trim)
            .filter(|w| !w.is_empty())
            .collect();
        if clean.contains('=') {
            let type_name = words[0].to_string();
            let (cname, value) = if type_name == "string" {
                // The value of a string constant is the raw rest of the line, comments included.
                let rest = raw
                    .trim_start()
                    .split_once(' ')
                    .map(|(_, r)| r)
                    .unwrap_or("");
                let (n, v) = rest.split_once('=').ok_or("string constant without =")?;
                (n.trim().to_string(), v.trim().to_string())
            } else {
                let joined: String = words[1..].concat();
                let (n, v) = joined.split_once('=').ok_or("constant without =")?;
                (n.to_string(), v.trim().to_string())
            };
            let comment = if type_name == "string" {
                String::new()
            } else {
                comment_of(raw)
            };
            constants.push(Constant {
                type_name,
                name: cname,
                value,
                comment,
            });
            continue;
        }
        if words.len() != 2 {
            return Err(format!("{package}/{name}: invalid declaration {raw:?}"));
        }
        let (base, array) = split_array(words[0])?;
        let resolved_base = if base.contains('/') || is_builtin(&base) {
            base.clone()
        } else if base == "Header" {
            "std_msgs/Header".to_string()
        } else {
            format!("{package}/{base}")
        };
        let suffix = &words[0][base.len()..];
        fields.push(Field {
            type_text: format!("{resolved_base}{suffix}"),
            base: resolved_base,
            array,
            name: words[1].to_string(),
            comment: comment_of(raw),
        });
    }
    Ok(Spec {
        package: package.to_string(),
        name: name.to_string(),
        text: text.to_string(),
        constants,
        fields,
    })
}

/// A parsed service: its request and response as messages named `<Name>Request` and
/// `<Name>Response` (as genpy names them).
#[derive(Debug, Clone)]
pub struct SrvSpec {
    pub package: String,
    pub name: String,
    pub request: Spec,
    pub response: Spec,
}

/// Parses `.srv` text the way genmsg's `load_srv_from_string` does: lines before the first
/// line starting with `---` (comments stripped) are the request, the rest the response, each
/// raw line followed by `\n` (so the texts, hence the full definitions, match genpy's).
pub fn parse_srv(package: &str, name: &str, text: &str) -> Result<SrvSpec, String> {
    let (mut request, mut response) = (String::new(), String::new());
    let mut in_response = false;
    for line in text.split('\n') {
        if strip_comment(line).starts_with("---") {
            in_response = true;
            continue;
        }
        let accum = if in_response {
            &mut response
        } else {
            &mut request
        };
        accum.push_str(line);
        accum.push('\n');
    }
    if !in_response {
        return Err(format!(
            "{package}/{name}.srv: no '---' between request and response"
        ));
    }
    Ok(SrvSpec {
        package: package.to_string(),
        name: name.to_string(),
        request: parse(package, &format!("{name}Request"), &request)?,
        response: parse(package, &format!("{name}Response"), &response)?,
    })
}

/// genmsg `compute_md5` of a service: the md5 of the request's md5 text followed by the
/// response's.
pub fn srv_md5sum(
    registry: &Registry,
    srv: &SrvSpec,
    md5: &dyn Fn(&[u8]) -> String,
) -> Result<String, String> {
    let text = md5_text(registry, &srv.request, md5)? + &md5_text(registry, &srv.response, md5)?;
    Ok(md5(text.as_bytes()))
}

/// All specs, by full name.
pub type Registry = BTreeMap<String, Spec>;

/// genmsg `compute_md5_text`.
pub fn md5_text(
    registry: &Registry,
    spec: &Spec,
    md5: &dyn Fn(&[u8]) -> String,
) -> Result<String, String> {
    let mut out = String::new();
    for c in &spec.constants {
        let _ = writeln!(out, "{} {}={}", c.type_name, c.name, c.value);
    }
    for f in &spec.fields {
        if is_builtin(&f.base) {
            let _ = writeln!(out, "{} {}", f.type_text, f.name);
        } else {
            let sub = registry
                .get(&f.base)
                .ok_or_else(|| format!("{}: unknown type {}", spec.full_name(), f.base))?;
            let _ = writeln!(out, "{} {}", md5sum(registry, sub, md5)?, f.name);
        }
    }
    Ok(out.trim().to_string())
}

/// The md5sum of a message type.
pub fn md5sum(
    registry: &Registry,
    spec: &Spec,
    md5: &dyn Fn(&[u8]) -> String,
) -> Result<String, String> {
    Ok(md5(md5_text(registry, spec, md5)?.as_bytes()))
}

fn dependencies(registry: &Registry, spec: &Spec, out: &mut Vec<String>) {
    for f in &spec.fields {
        if is_builtin(&f.base) || out.contains(&f.base) {
            continue;
        }
        out.push(f.base.clone());
        if let Some(sub) = registry.get(&f.base) {
            dependencies(registry, sub, out);
        }
    }
}

/// genmsg `compute_full_text`: the `message_definition` connection-header field.
pub fn full_text(registry: &Registry, spec: &Spec) -> String {
    let mut out = String::new();
    out.push_str(&spec.text);
    out.push('\n');
    let mut deps = Vec::new();
    dependencies(registry, spec, &mut deps);
    for d in deps {
        out.push_str(&"=".repeat(80));
        out.push('\n');
        let _ = writeln!(out, "MSG: {d}");
        out.push_str(&registry[&d].text);
        out.push('\n');
    }
    out.pop();
    out
}

fn rust_base(base: &str) -> String {
    match base {
        "bool" => "bool".into(),
        "int8" | "byte" => "i8".into(),
        "uint8" | "char" => "u8".into(),
        "int16" => "i16".into(),
        "uint16" => "u16".into(),
        "int32" => "i32".into(),
        "uint32" => "u32".into(),
        "int64" => "i64".into(),
        "uint64" => "u64".into(),
        "float32" => "f32".into(),
        "float64" => "f64".into(),
        "string" => "::std::string::String".into(),
        "time" => "crate::Time".into(),
        "duration" => "crate::Duration".into(),
        other => {
            let (pkg, name) = other.split_once('/').expect("resolved type");
            format!("crate::{pkg}::{name}")
        }
    }
}

fn rust_field_name(name: &str) -> String {
    match name {
        "type" | "struct" | "fn" | "mod" | "ref" | "match" | "move" | "loop" | "use" | "self"
        | "in" => {
            format!("{name}_")
        }
        _ => name.to_string(),
    }
}

fn rust_const_value(c: &Constant) -> (String, String) {
    let ty = rust_base(&c.type_name);
    if c.type_name == "string" {
        ("&str".into(), format!("{:?}", c.value))
    } else if c.type_name == "bool" {
        (
            "bool".into(),
            if c.value == "1" || c.value == "True" {
                "true"
            } else {
                "false"
            }
            .into(),
        )
    } else if c.type_name.starts_with("float") {
        let v = if c.value.contains('.') || c.value.contains('e') {
            c.value.clone()
        } else {
            format!("{}.0", c.value)
        };
        (ty, v)
    } else {
        (ty, c.value.clone())
    }
}

/// Emits the Rust code of every spec in `registry` and every service, one module per package.
pub fn generate(
    registry: &Registry,
    services: &[SrvSpec],
    md5: &dyn Fn(&[u8]) -> String,
) -> Result<String, String> {
    let mut packages: BTreeMap<&str, Vec<&Spec>> = BTreeMap::new();
    for spec in registry.values() {
        packages.entry(&spec.package).or_default().push(spec);
    }
    let mut out = String::new();
    for (pkg, specs) in packages {
        let _ = writeln!(
            out,
            "/// Messages of the ROS 1 package `{pkg}`, generated from its `.msg` and `.srv` files."
        );
        let _ = writeln!(out, "pub mod {pkg} {{");
        for spec in specs {
            emit_spec(&mut out, registry, spec, md5)?;
        }
        for srv in services.iter().filter(|s| s.package == pkg) {
            emit_srv(&mut out, registry, srv, md5)?;
        }
        let _ = writeln!(out, "}}");
    }
    Ok(out)
}

fn emit_srv(
    out: &mut String,
    registry: &Registry,
    srv: &SrvSpec,
    md5: &dyn Fn(&[u8]) -> String,
) -> Result<(), String> {
    let full = format!("{}/{}", srv.package, srv.name);
    let _ = writeln!(
        out,
        "    /// ROS 1 service `{full}` (generated from `msg/{full}.srv`)."
    );
    let _ = writeln!(
        out,
        "    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]"
    );
    let _ = writeln!(out, "    pub struct {};", srv.name);
    let _ = writeln!(out, "    impl crate::RosService for {} {{", srv.name);
    let _ = writeln!(out, "        const TYPE: &'static str = {full:?};");
    let _ = writeln!(
        out,
        "        const MD5SUM: &'static str = {:?};",
        srv_md5sum(registry, srv, md5)?
    );
    let _ = writeln!(out, "        type Request = {};", srv.request.name);
    let _ = writeln!(out, "        type Response = {};", srv.response.name);
    let _ = writeln!(out, "    }}");
    Ok(())
}

fn emit_spec(
    out: &mut String,
    registry: &Registry,
    spec: &Spec,
    md5: &dyn Fn(&[u8]) -> String,
) -> Result<(), String> {
    let full = spec.full_name();
    let _ = writeln!(
        out,
        "    /// ROS 1 message `{full}` (generated from `msg/{full}.msg`)."
    );
    let _ = writeln!(out, "    #[derive(Debug, Clone, PartialEq, Default)]");
    let _ = writeln!(out, "    pub struct {} {{", spec.name);
    for f in &spec.fields {
        let base = rust_base(&f.base);
        let ty = match f.array {
            Array::None => base,
            Array::Variable => format!("::std::vec::Vec<{base}>"),
            Array::Fixed(n) => format!("[{base}; {n}]"),
        };
        let doc = if f.comment.is_empty() {
            format!("`{} {}`", f.type_text, f.name)
        } else {
            format!("`{} {}`: {}", f.type_text, f.name, f.comment)
        };
        let _ = writeln!(out, "        #[doc = {doc:?}]");
        let _ = writeln!(out, "        pub {}: {ty},", rust_field_name(&f.name));
    }
    let _ = writeln!(out, "    }}");
    if !spec.constants.is_empty() {
        let _ = writeln!(out, "    impl {} {{", spec.name);
        for c in &spec.constants {
            let (ty, value) = rust_const_value(c);
            let doc = format!("`{} {}={}` {}", c.type_name, c.name, c.value, c.comment);
            let _ = writeln!(out, "        #[doc = {:?}]", doc.trim());
            let _ = writeln!(out, "        pub const {}: {ty} = {value};", c.name);
        }
        let _ = writeln!(out, "    }}");
    }
    let fields: Vec<String> = spec
        .fields
        .iter()
        .map(|f| rust_field_name(&f.name))
        .collect();
    let _ = writeln!(out, "    impl crate::Wire for {} {{", spec.name);
    let _ = writeln!(out, "        fn wire_len(&self) -> usize {{");
    let sum: Vec<String> = fields
        .iter()
        .map(|f| format!("crate::Wire::wire_len(&self.{f})"))
        .collect();
    let sum = if sum.is_empty() {
        "0".to_string()
    } else {
        sum.join(" + ")
    };
    let _ = writeln!(out, "            {sum}");
    let _ = writeln!(out, "        }}");
    let _ = writeln!(
        out,
        "        fn write(&self, out: &mut ::std::vec::Vec<u8>) {{"
    );
    let _ = writeln!(out, "            let _ = &out;");
    for f in &fields {
        let _ = writeln!(out, "            crate::Wire::write(&self.{f}, out);");
    }
    let _ = writeln!(out, "        }}");
    let _ = writeln!(
        out,
        "        fn read(r: &mut crate::Reader<'_>) -> ::std::result::Result<Self, crate::DecodeError> {{"
    );
    let _ = writeln!(out, "            let _ = &r;");
    let _ = writeln!(out, "            Ok(Self {{");
    for (f, spec_field) in fields.iter().zip(&spec.fields) {
        let _ = writeln!(
            out,
            "                {f}: r.field({:?}, crate::Wire::read)?,",
            spec_field.name
        );
    }
    let _ = writeln!(out, "            }})");
    let _ = writeln!(out, "        }}");
    let _ = writeln!(out, "    }}");
    let _ = writeln!(out, "    impl crate::RosMessage for {} {{", spec.name);
    let _ = writeln!(out, "        const TYPE: &'static str = {full:?};");
    let _ = writeln!(
        out,
        "        const MD5SUM: &'static str = {:?};",
        md5sum(registry, spec, md5)?
    );
    let _ = writeln!(
        out,
        "        const DEFINITION: &'static str = {:?};",
        full_text(registry, spec)
    );
    let _ = writeln!(out, "    }}");
    Ok(())
}
