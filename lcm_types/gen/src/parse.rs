//! A parser for LCM type definition files (`docs/content/lcm-type-ref.md` grammar):
//! `package`, `struct` with members, comma lists, array dimensions and `const` members.
//! Legacy `enum`s are rejected: serocs does not use them.

use crate::ast::{Constant, Dim, Member, Primitive, Struct, TypeRef};

/// A syntax error, with the file and line it was found at.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// The file name given to [`parse_file`].
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// What was wrong.
    pub message: String,
}

impl std::fmt::Display for ParseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}: {}", self.file, self.line, self.message)
    }
}

impl std::error::Error for ParseError {}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Word(String),
    Punct(char),
    Comment(String),
}

struct Lexer<'a> {
    file: &'a str,
    toks: Vec<(Tok, usize)>,
    pos: usize,
}

fn lex(file: &str, text: &str) -> Result<Vec<(Tok, usize)>, ParseError> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    let mut line = 1;
    while i < chars.len() {
        let c = chars[i];
        if c == '\n' {
            line += 1;
            i += 1;
        } else if c.is_whitespace() {
            i += 1;
        } else if c == '/' && chars.get(i + 1) == Some(&'/') {
            let start = i + 2;
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
            let body: String = chars[start..i].iter().collect();
            out.push((Tok::Comment(body.trim().to_string()), line));
        } else if c == '/' && chars.get(i + 1) == Some(&'*') {
            let start_line = line;
            i += 2;
            let start = i;
            while i + 1 < chars.len() && !(chars[i] == '*' && chars[i + 1] == '/') {
                if chars[i] == '\n' {
                    line += 1;
                }
                i += 1;
            }
            if i + 1 >= chars.len() {
                return Err(ParseError {
                    file: file.into(),
                    line: start_line,
                    message: "unterminated /* comment".into(),
                });
            }
            let body: String = chars[start..i].iter().collect();
            for l in body.lines() {
                let l = l.trim().trim_start_matches('*').trim();
                if !l.is_empty() {
                    out.push((Tok::Comment(l.to_string()), start_line));
                }
            }
            i += 2;
        } else if "{}[];,=".contains(c) {
            out.push((Tok::Punct(c), line));
            i += 1;
        } else if c.is_alphanumeric() || "_.-+".contains(c) {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || "_.-+".contains(chars[i])) {
                i += 1;
            }
            out.push((Tok::Word(chars[start..i].iter().collect()), line));
        } else {
            return Err(ParseError {
                file: file.into(),
                line,
                message: format!("unexpected character {c:?}"),
            });
        }
    }
    Ok(out)
}

impl Lexer<'_> {
    fn err(&self, message: impl Into<String>) -> ParseError {
        let line = self
            .toks
            .get(self.pos)
            .or(self.toks.last())
            .map_or(1, |t| t.1);
        ParseError {
            file: self.file.into(),
            line,
            message: message.into(),
        }
    }

    /// Comments collected since the last statement, then the next real token.
    fn take_docs(&mut self) -> Vec<String> {
        let mut docs = Vec::new();
        while let Some((Tok::Comment(c), _)) = self.toks.get(self.pos) {
            docs.push(c.clone());
            self.pos += 1;
        }
        docs
    }

    fn skip_comments(&mut self) {
        while let Some((Tok::Comment(_), _)) = self.toks.get(self.pos) {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<&Tok> {
        self.skip_comments();
        self.toks.get(self.pos).map(|t| &t.0)
    }

    fn next(&mut self) -> Result<Tok, ParseError> {
        self.skip_comments();
        let t = self
            .toks
            .get(self.pos)
            .map(|t| t.0.clone())
            .ok_or_else(|| self.err("unexpected end of file"))?;
        self.pos += 1;
        Ok(t)
    }

    fn word(&mut self, what: &str) -> Result<String, ParseError> {
        match self.next()? {
            Tok::Word(w) => Ok(w),
            other => {
                self.pos -= 1;
                Err(self.err(format!("expected {what}, found {other:?}")))
            }
        }
    }

    fn punct(&mut self, p: char) -> Result<(), ParseError> {
        match self.next()? {
            Tok::Punct(c) if c == p => Ok(()),
            other => {
                self.pos -= 1;
                Err(self.err(format!("expected '{p}', found {other:?}")))
            }
        }
    }

    fn eat(&mut self, p: char) -> bool {
        if self.peek() == Some(&Tok::Punct(p)) {
            self.pos += 1;
            true
        } else {
            false
        }
    }
}

fn is_ident(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Parses one `.lcm` file into its structs. Types named without a package resolve to the file's
/// package, as lcm-gen does; a file without `package` has the empty package.
pub fn parse_file(file: &str, text: &str) -> Result<Vec<Struct>, ParseError> {
    let mut lx = Lexer {
        file,
        toks: lex(file, text)?,
        pos: 0,
    };
    let mut package = String::new();
    let mut structs = Vec::new();
    loop {
        let doc = lx.take_docs();
        let Some(tok) = lx.peek().cloned() else { break };
        match tok {
            Tok::Word(w) if w == "package" => {
                lx.pos += 1;
                package = lx.word("a package name")?;
                if !package.split('.').all(is_ident) {
                    return Err(lx.err(format!("bad package name {package:?}")));
                }
                lx.punct(';')?;
            }
            Tok::Word(w) if w == "struct" => {
                lx.pos += 1;
                structs.push(parse_struct(&mut lx, &package, doc)?);
            }
            Tok::Word(w) if w == "enum" => {
                return Err(lx.err("legacy LCM enums are not supported"));
            }
            other => return Err(lx.err(format!("expected 'package' or 'struct', found {other:?}"))),
        }
    }
    Ok(structs)
}

fn parse_struct(lx: &mut Lexer<'_>, package: &str, doc: Vec<String>) -> Result<Struct, ParseError> {
    let name = lx.word("a struct name")?;
    if !is_ident(&name) {
        return Err(lx.err(format!("bad struct name {name:?}")));
    }
    lx.punct('{')?;
    let mut s = Struct {
        package: package.to_string(),
        name,
        members: Vec::new(),
        constants: Vec::new(),
        doc,
    };
    loop {
        let doc = lx.take_docs();
        if lx.eat('}') {
            break;
        }
        let first = lx.word("a member type or 'const'")?;
        if first == "const" {
            let ty_name = lx.word("a constant type")?;
            let ty = Primitive::from_name(&ty_name)
                .filter(|p| p.is_integer() || matches!(p, Primitive::Float | Primitive::Double))
                .ok_or_else(|| {
                    lx.err(format!(
                        "constant type {ty_name:?} is not an integer or float"
                    ))
                })?;
            loop {
                let name = lx.word("a constant name")?;
                lx.punct('=')?;
                let value = lx.word("a constant value")?;
                check_const_value(lx, ty, &value)?;
                s.constants.push(Constant {
                    name,
                    ty,
                    value,
                    doc: doc.clone(),
                });
                if !lx.eat(',') {
                    break;
                }
            }
            lx.punct(';')?;
            continue;
        }
        let ty = match Primitive::from_name(&first) {
            Some(p) => TypeRef::Primitive(p),
            None if first.contains('.') => TypeRef::Struct(first.clone()),
            None if package.is_empty() => TypeRef::Struct(first.clone()),
            None => TypeRef::Struct(format!("{package}.{first}")),
        };
        if let TypeRef::Struct(n) = &ty
            && !n.split('.').all(is_ident)
        {
            return Err(lx.err(format!("bad type name {first:?}")));
        }
        loop {
            let name = lx.word("a member name")?;
            if !is_ident(&name) {
                return Err(lx.err(format!("bad member name {name:?}")));
            }
            let mut dims = Vec::new();
            while lx.eat('[') {
                let d = lx.word("an array size")?;
                lx.punct(']')?;
                dims.push(if let Ok(n) = d.parse::<usize>() {
                    Dim::Const(n, d)
                } else if is_ident(&d) {
                    Dim::Var(d)
                } else {
                    return Err(lx.err(format!("bad array size {d:?}")));
                });
            }
            s.members.push(Member {
                name,
                ty: ty.clone(),
                dims,
                doc: doc.clone(),
            });
            if !lx.eat(',') {
                break;
            }
        }
        lx.punct(';')?;
    }
    Ok(s)
}

fn check_const_value(lx: &Lexer<'_>, ty: Primitive, v: &str) -> Result<(), ParseError> {
    let ok = match ty {
        Primitive::Int8 => parse_int(v).is_some_and(|x| i8::try_from(x).is_ok()),
        Primitive::Int16 => parse_int(v).is_some_and(|x| i16::try_from(x).is_ok()),
        Primitive::Int32 => parse_int(v).is_some_and(|x| i32::try_from(x).is_ok()),
        Primitive::Int64 => parse_int(v).is_some(),
        _ => v.parse::<f64>().is_ok(),
    };
    if ok {
        Ok(())
    } else {
        Err(lx.err(format!(
            "constant value {v:?} does not fit {}",
            ty.lcm_name()
        )))
    }
}

/// A decimal or `0x` hexadecimal integer constant.
pub fn parse_int(v: &str) -> Option<i64> {
    let (neg, body) = match v.strip_prefix('-') {
        Some(b) => (true, b),
        None => (false, v),
    };
    let mag = if let Some(h) = body.strip_prefix("0x").or_else(|| body.strip_prefix("0X")) {
        i128::from_str_radix(h, 16).ok()?
    } else {
        body.parse::<i128>().ok()?
    };
    i64::try_from(if neg { -mag } else { mag }).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_comma_lists_arrays_and_constants() {
        let src = "package hrc;\n// a point\nstruct vec3_t { double x, y; double z; }\n\
                   struct t { int32_t n; float w[2][n]; hrc.vec3_t p; vec3_t q[3];\n\
                   const int8_t A = 0, B = -1; const double G = 9.81; }";
        let s = parse_file("x.lcm", src).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].doc, vec!["a point".to_string()]);
        let names: Vec<_> = s[0].members.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["x", "y", "z"]);
        let t = &s[1];
        assert_eq!(t.full_name(), "hrc.t");
        assert_eq!(
            t.members[1].dims,
            vec![Dim::Const(2, "2".into()), Dim::Var("n".into())]
        );
        assert_eq!(t.members[2].ty, TypeRef::Struct("hrc.vec3_t".into()));
        assert_eq!(t.members[3].ty, TypeRef::Struct("hrc.vec3_t".into()));
        assert_eq!(t.constants.len(), 3);
        assert_eq!(t.constants[1].value, "-1");
    }

    #[test]
    fn reports_the_line_of_an_error() {
        let e = parse_file("bad.lcm", "package p;\nstruct s {\n int32_t a\n}").unwrap_err();
        assert_eq!(e.line, 4);
        assert!(e.message.contains("expected ';'"), "{e}");
        let e = parse_file("bad.lcm", "struct s { const int8_t A = 300; }").unwrap_err();
        assert!(e.message.contains("does not fit"), "{e}");
    }
}
