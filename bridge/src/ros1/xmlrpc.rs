//! XML-RPC values, calls and responses in the dialect roscpp's xmlrpcpp accepts (notes §2.2).
//!
//! The encoder emits strings untyped-free as `<string>…</string>` (never `<string/>`), ints
//! as `<i4>`, and has no i8 or nil at all, so every value it writes parses in xmlrpcpp. The
//! parser accepts what roscpp and rospy emit: untyped `<value>text</value>` strings, empty
//! `<value></value>`, `<int>`/`<i4>`, and entities. It is a small hand-written scanner over
//! the bytes: bounded nesting ([`MAX_DEPTH`]) and bounded input (the HTTP layer caps the body),
//! typed errors naming the byte offset, never a panic.

use std::fmt::Write as _;

/// Deepest nesting of arrays/structs accepted; the ROS APIs need 4.
pub const MAX_DEPTH: usize = 32;

/// One XML-RPC value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `<i4>` / `<int>`: 32-bit signed.
    Int(i32),
    /// `<boolean>` 0 or 1.
    Bool(bool),
    /// `<double>`.
    Double(f64),
    /// `<string>` or an untyped value.
    Str(String),
    /// `<array>`.
    Array(Vec<Value>),
    /// `<struct>`, members in document order.
    Struct(Vec<(String, Value)>),
    /// `<base64>`, kept as its text (the ROS APIs never use it).
    Base64(String),
    /// `<dateTime.iso8601>`, kept as its text.
    DateTime(String),
}

impl Value {
    /// The string inside, if this is a string.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The int inside, if this is an int.
    pub fn as_int(&self) -> Option<i32> {
        match self {
            Value::Int(i) => Some(*i),
            _ => None,
        }
    }

    /// The items, if this is an array.
    pub fn as_array(&self) -> Option<&[Value]> {
        match self {
            Value::Array(a) => Some(a),
            _ => None,
        }
    }

    /// A string value.
    pub fn str(s: impl Into<String>) -> Self {
        Value::Str(s.into())
    }

    /// Appends `<value>…</value>` to `out`.
    pub fn write_xml(&self, out: &mut String) {
        out.push_str("<value>");
        match self {
            Value::Int(i) => {
                let _ = write!(out, "<i4>{i}</i4>");
            }
            Value::Bool(b) => {
                let _ = write!(out, "<boolean>{}</boolean>", u8::from(*b));
            }
            Value::Double(d) => {
                // xmlrpcpp parses with strtod; non-finite values are not representable.
                let d = if d.is_finite() { *d } else { 0.0 };
                let _ = write!(out, "<double>{d:?}</double>");
            }
            Value::Str(s) => {
                out.push_str("<string>");
                escape_into(s, out);
                out.push_str("</string>");
            }
            Value::Array(items) => {
                out.push_str("<array><data>");
                for item in items {
                    item.write_xml(out);
                }
                out.push_str("</data></array>");
            }
            Value::Struct(members) => {
                out.push_str("<struct>");
                for (name, value) in members {
                    out.push_str("<member><name>");
                    escape_into(name, out);
                    out.push_str("</name>");
                    value.write_xml(out);
                    out.push_str("</member>");
                }
                out.push_str("</struct>");
            }
            Value::Base64(b) => {
                let _ = write!(out, "<base64>{b}</base64>");
            }
            Value::DateTime(t) => {
                out.push_str("<dateTime.iso8601>");
                escape_into(t, out);
                out.push_str("</dateTime.iso8601>");
            }
        }
        out.push_str("</value>");
    }
}

fn escape_into(s: &str, out: &mut String) {
    for c in s.chars() {
        match c {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            _ => out.push(c),
        }
    }
}

/// A `<methodCall>` document.
pub fn encode_call(method: &str, params: &[Value]) -> String {
    let mut out = String::from("<?xml version=\"1.0\"?>\n<methodCall><methodName>");
    escape_into(method, &mut out);
    out.push_str("</methodName>\n<params>");
    for p in params {
        out.push_str("<param>");
        p.write_xml(&mut out);
        out.push_str("</param>");
    }
    out.push_str("</params></methodCall>\n");
    out
}

/// A `<methodResponse>` carrying one value.
pub fn encode_response(value: &Value) -> String {
    let mut out = String::from("<?xml version=\"1.0\"?>\n<methodResponse><params><param>");
    value.write_xml(&mut out);
    out.push_str("</param></params></methodResponse>\n");
    out
}

/// A `<methodResponse>` carrying a fault.
pub fn encode_fault(code: i32, message: &str) -> String {
    let mut out = String::from("<?xml version=\"1.0\"?>\n<methodResponse><fault>");
    Value::Struct(vec![
        ("faultCode".into(), Value::Int(code)),
        ("faultString".into(), Value::str(message)),
    ])
    .write_xml(&mut out);
    out.push_str("</fault></methodResponse>\n");
    out
}

/// Why an XML-RPC document was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum XmlRpcError {
    /// Not the expected tag (or end of input) at this byte offset.
    #[error("expected {expected} at byte {offset}")]
    Expected {
        /// What the parser wanted.
        expected: &'static str,
        /// Where.
        offset: usize,
    },
    /// A scalar's text did not parse as its type.
    #[error("bad {kind} value {text:?} at byte {offset}")]
    BadScalar {
        /// The type tag.
        kind: &'static str,
        /// The text.
        text: String,
        /// Where.
        offset: usize,
    },
    /// Arrays/structs nested deeper than [`MAX_DEPTH`].
    #[error("nesting deeper than {MAX_DEPTH} at byte {offset}")]
    TooDeep {
        /// Where.
        offset: usize,
    },
    /// An unknown `&entity;`.
    #[error("bad entity at byte {offset}")]
    BadEntity {
        /// Where.
        offset: usize,
    },
    /// The body is not UTF-8.
    #[error("document is not UTF-8")]
    NotUtf8,
    /// The peer answered with a fault.
    #[error("fault {code}: {message}")]
    Fault {
        /// faultCode.
        code: i32,
        /// faultString.
        message: String,
    },
}

/// A parsed `<methodCall>`.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodCall {
    /// The method name.
    pub method: String,
    /// The parameters.
    pub params: Vec<Value>,
}

/// Parses a `<methodCall>` document.
pub fn parse_call(doc: &[u8]) -> Result<MethodCall, XmlRpcError> {
    let text = std::str::from_utf8(doc).map_err(|_| XmlRpcError::NotUtf8)?;
    let mut p = Parser { s: text, pos: 0 };
    p.prolog();
    p.open("methodCall")?;
    p.open("methodName")?;
    let method = p.text_until_close("methodName")?;
    let mut params = Vec::new();
    if p.try_open("params") {
        while p.try_open("param") {
            params.push(p.value(0)?);
            p.close("param")?;
        }
        p.close("params")?;
    } else {
        p.try_empty("params");
    }
    p.close("methodCall")?;
    Ok(MethodCall { method, params })
}

/// Parses a `<methodResponse>`: its value, or [`XmlRpcError::Fault`].
pub fn parse_response(doc: &[u8]) -> Result<Value, XmlRpcError> {
    let text = std::str::from_utf8(doc).map_err(|_| XmlRpcError::NotUtf8)?;
    let mut p = Parser { s: text, pos: 0 };
    p.prolog();
    p.open("methodResponse")?;
    if p.try_open("fault") {
        let v = p.value(0)?;
        let (mut code, mut message) = (0, String::new());
        if let Value::Struct(members) = v {
            for (k, v) in members {
                match (k.as_str(), v) {
                    ("faultCode", Value::Int(c)) => code = c,
                    ("faultString", Value::Str(s)) => message = s,
                    _ => {}
                }
            }
        }
        return Err(XmlRpcError::Fault { code, message });
    }
    p.open("params")?;
    p.open("param")?;
    let v = p.value(0)?;
    p.close("param")?;
    p.close("params")?;
    p.close("methodResponse")?;
    Ok(v)
}

struct Parser<'a> {
    s: &'a str,
    pos: usize,
}

impl Parser<'_> {
    fn rest(&self) -> &str {
        &self.s[self.pos..]
    }

    fn skip_ws(&mut self) {
        let trimmed = self.rest().trim_start();
        self.pos = self.s.len() - trimmed.len();
    }

    fn prolog(&mut self) {
        self.skip_ws();
        if self.rest().starts_with("<?")
            && let Some(end) = self.rest().find("?>")
        {
            self.pos += end + 2;
        }
    }

    /// Consumes `<tag>` (allowing whitespace before it), or fails.
    fn open(&mut self, tag: &'static str) -> Result<(), XmlRpcError> {
        if self.try_open(tag) {
            Ok(())
        } else {
            Err(XmlRpcError::Expected {
                expected: tag,
                offset: self.pos,
            })
        }
    }

    fn try_open(&mut self, tag: &str) -> bool {
        let save = self.pos;
        self.skip_ws();
        let r = self.rest();
        if let Some(after) = r.strip_prefix('<').and_then(|x| x.strip_prefix(tag))
            && let Some(after) = after.trim_start().strip_prefix('>')
        {
            self.pos = self.s.len() - after.len();
            return true;
        }
        self.pos = save;
        false
    }

    /// Consumes `<tag/>`.
    fn try_empty(&mut self, tag: &str) -> bool {
        let save = self.pos;
        self.skip_ws();
        let r = self.rest();
        if let Some(after) = r.strip_prefix('<').and_then(|x| x.strip_prefix(tag))
            && let Some(after) = after.trim_start().strip_prefix("/>")
        {
            self.pos = self.s.len() - after.len();
            return true;
        }
        self.pos = save;
        false
    }

    fn close(&mut self, tag: &'static str) -> Result<(), XmlRpcError> {
        self.skip_ws();
        let r = self.rest();
        if let Some(after) = r.strip_prefix("</").and_then(|x| x.strip_prefix(tag))
            && let Some(after) = after.trim_start().strip_prefix('>')
        {
            self.pos = self.s.len() - after.len();
            return Ok(());
        }
        Err(XmlRpcError::Expected {
            expected: tag,
            offset: self.pos,
        })
    }

    /// Raw text up to `</tag>`, entities decoded; consumes the closing tag.
    fn text_until_close(&mut self, tag: &'static str) -> Result<String, XmlRpcError> {
        let start = self.pos;
        let end = self.rest().find('<').ok_or(XmlRpcError::Expected {
            expected: tag,
            offset: start,
        })?;
        let raw = &self.s[start..start + end];
        self.pos += end;
        self.close(tag)?;
        unescape(raw, start)
    }

    fn value(&mut self, depth: usize) -> Result<Value, XmlRpcError> {
        if depth > MAX_DEPTH {
            return Err(XmlRpcError::TooDeep { offset: self.pos });
        }
        if self.try_empty("value") {
            return Ok(Value::Str(String::new()));
        }
        self.open("value")?;
        // Untyped: text directly up to `</value>` (whitespace included, as xmlrpcpp keeps it).
        let start = self.pos;
        let next_tag = self.rest().find('<').ok_or(XmlRpcError::Expected {
            expected: "</value>",
            offset: start,
        })?;
        if self.rest()[next_tag..].starts_with("</value") {
            let raw = &self.s[start..start + next_tag];
            self.pos += next_tag;
            self.close("value")?;
            return Ok(Value::Str(unescape(raw, start)?));
        }
        let v = self.typed(depth)?;
        self.close("value")?;
        Ok(v)
    }

    fn scalar<T: std::str::FromStr>(&mut self, tag: &'static str) -> Result<T, XmlRpcError> {
        let offset = self.pos;
        let text = self.text_until_close(tag)?;
        text.trim().parse().map_err(|_| XmlRpcError::BadScalar {
            kind: tag,
            text,
            offset,
        })
    }

    fn typed(&mut self, depth: usize) -> Result<Value, XmlRpcError> {
        if self.try_open("i4") {
            return Ok(Value::Int(self.scalar("i4")?));
        }
        if self.try_open("int") {
            return Ok(Value::Int(self.scalar("int")?));
        }
        if self.try_open("boolean") {
            let offset = self.pos;
            return match self.text_until_close("boolean")?.trim() {
                "0" => Ok(Value::Bool(false)),
                "1" => Ok(Value::Bool(true)),
                other => Err(XmlRpcError::BadScalar {
                    kind: "boolean",
                    text: other.into(),
                    offset,
                }),
            };
        }
        if self.try_open("double") {
            return Ok(Value::Double(self.scalar("double")?));
        }
        if self.try_open("string") {
            return Ok(Value::Str(self.text_until_close("string")?));
        }
        if self.try_empty("string") {
            return Ok(Value::Str(String::new()));
        }
        if self.try_open("base64") {
            return Ok(Value::Base64(self.text_until_close("base64")?));
        }
        if self.try_open("dateTime.iso8601") {
            return Ok(Value::DateTime(self.text_until_close("dateTime.iso8601")?));
        }
        if self.try_open("array") {
            let mut items = Vec::new();
            if self.try_open("data") {
                while !self.peek_close() {
                    items.push(self.value(depth + 1)?);
                }
                self.close("data")?;
            } else {
                self.try_empty("data");
            }
            self.close("array")?;
            return Ok(Value::Array(items));
        }
        if self.try_open("struct") {
            let mut members = Vec::new();
            while self.try_open("member") {
                self.open("name")?;
                let name = self.text_until_close("name")?;
                let v = self.value(depth + 1)?;
                self.close("member")?;
                members.push((name, v));
            }
            self.close("struct")?;
            return Ok(Value::Struct(members));
        }
        Err(XmlRpcError::Expected {
            expected: "a value type tag",
            offset: self.pos,
        })
    }

    fn peek_close(&mut self) -> bool {
        self.skip_ws();
        self.rest().starts_with("</") || self.rest().is_empty()
    }
}

fn unescape(raw: &str, offset: usize) -> Result<String, XmlRpcError> {
    if !raw.contains('&') {
        return Ok(raw.to_string());
    }
    let mut out = String::with_capacity(raw.len());
    let mut rest = raw;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        let after = &rest[i + 1..];
        let end = after
            .find(';')
            .ok_or(XmlRpcError::BadEntity { offset: offset + i })?;
        let name = &after[..end];
        let c = match name {
            "lt" => '<',
            "gt" => '>',
            "amp" => '&',
            "quot" => '"',
            "apos" => '\'',
            _ => {
                let code = if let Some(hex) = name.strip_prefix("#x") {
                    u32::from_str_radix(hex, 16).ok()
                } else {
                    name.strip_prefix('#').and_then(|d| d.parse().ok())
                };
                code.and_then(char::from_u32)
                    .ok_or(XmlRpcError::BadEntity { offset: offset + i })?
            }
        };
        out.push(c);
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn parses_the_roscpp_request_topic_call_verbatim() {
        let doc = b"<?xml version=\"1.0\"?>\n<methodCall><methodName>requestTopic</methodName>\n<params><param><value>/tf_echo_1797152772640828582</value></param><param><value>/tf</value></param><param><value><array><data><value><array><data><value>TCPROS</value></data></array></value></data></array></value></param></params></methodCall>\n";
        let call = parse_call(doc).unwrap();
        assert_eq!(call.method, "requestTopic");
        assert_eq!(
            call.params,
            vec![
                Value::str("/tf_echo_1797152772640828582"),
                Value::str("/tf"),
                Value::Array(vec![Value::Array(vec![Value::str("TCPROS")])]),
            ]
        );
    }

    #[test]
    fn accepts_untyped_empty_int_and_i4() {
        let doc = b"<methodResponse><params><param><value><array><data><value><int>1</int></value><value></value><value/><value><i4>-7</i4></value><value><boolean>1</boolean></value><value>a &amp; b</value></data></array></value></param></params></methodResponse>";
        let v = parse_response(doc).unwrap();
        assert_eq!(
            v,
            Value::Array(vec![
                Value::Int(1),
                Value::str(""),
                Value::str(""),
                Value::Int(-7),
                Value::Bool(true),
                Value::str("a & b"),
            ])
        );
    }

    #[test]
    fn rospy_style_struct_with_whitespace_parses() {
        let doc = b"<?xml version='1.0'?>\n<methodResponse>\n<params>\n<param>\n<value><array><data>\n<value><int>1</int></value>\n<value><string>Parameter [/hrc]</string></value>\n<value><struct>\n<member>\n<name>rate</name>\n<value><double>50.0</double></value>\n</member>\n</struct></value>\n</data></array></value>\n</param>\n</params>\n</methodResponse>\n";
        let v = parse_response(doc).unwrap();
        assert_eq!(
            v,
            Value::Array(vec![
                Value::Int(1),
                Value::str("Parameter [/hrc]"),
                Value::Struct(vec![("rate".into(), Value::Double(50.0))]),
            ])
        );
    }

    #[test]
    fn faults_are_reported() {
        let doc = encode_fault(-1, "fooBar: unknown method name");
        assert_eq!(
            parse_response(doc.as_bytes()),
            Err(XmlRpcError::Fault {
                code: -1,
                message: "fooBar: unknown method name".into()
            })
        );
    }

    #[test]
    fn encoder_never_emits_what_xmlrpcpp_rejects() {
        let v = Value::Array(vec![
            Value::str(""),
            Value::Int(i32::MAX),
            Value::Struct(vec![("k".into(), Value::str("<&>"))]),
        ]);
        let doc = encode_response(&v);
        assert!(!doc.contains("<string/>") && !doc.contains("<i8>") && !doc.contains("<nil"));
        assert!(doc.contains("<string></string>") && doc.contains("<i4>2147483647</i4>"));
        assert_eq!(parse_response(doc.as_bytes()).unwrap(), v);
    }

    #[test]
    fn hostile_documents_are_errors() {
        assert!(parse_call(b"").is_err());
        assert!(parse_call(b"<methodCall><methodName>x").is_err());
        assert!(parse_response(b"<methodResponse><params><param><value><i4>99999999999</i4></value></param></params></methodResponse>").is_err());
        let deep = format!(
            "<methodResponse><params><param>{}{}</param></params></methodResponse>",
            "<value><array><data>".repeat(100),
            "</data></array></value>".repeat(100)
        );
        assert!(matches!(
            parse_response(deep.as_bytes()),
            Err(XmlRpcError::TooDeep { .. })
        ));
        assert!(parse_response(b"<methodResponse><params><param><value>&bogus;</value></param></params></methodResponse>").is_err());
    }

    fn arb_value() -> impl Strategy<Value = Value> {
        let leaf = prop_oneof![
            any::<i32>().prop_map(Value::Int),
            any::<bool>().prop_map(Value::Bool),
            (-1e12f64..1e12).prop_map(Value::Double),
            "[ -~]{0,12}".prop_map(Value::Str),
        ];
        leaf.prop_recursive(4, 32, 6, |inner| {
            prop_oneof![
                prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
                prop::collection::vec(("[a-z]{1,6}", inner), 0..4).prop_map(Value::Struct),
            ]
        })
    }

    proptest! {
        #[test]
        fn values_round_trip(v in arb_value()) {
            let doc = encode_call("m", std::slice::from_ref(&v));
            let call = parse_call(doc.as_bytes()).unwrap();
            prop_assert_eq!(call.params, vec![v]);
        }

        #[test]
        fn garbage_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
            let _ = parse_call(&bytes);
            let _ = parse_response(&bytes);
        }
    }
}
