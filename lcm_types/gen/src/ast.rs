//! The parsed form of an LCM type definition.

/// The primitive LCM types (`lcmgen.c`'s legal set). LCM has no unsigned integers; `byte` is the
/// only unsigned one (uint8 in C).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    /// `int8_t`
    Int8,
    /// `int16_t`
    Int16,
    /// `int32_t`
    Int32,
    /// `int64_t`
    Int64,
    /// `float` (IEEE-754 binary32)
    Float,
    /// `double` (IEEE-754 binary64)
    Double,
    /// `boolean`, one byte
    Boolean,
    /// `byte`, one unsigned byte
    Byte,
    /// `string`: int32 length including the NUL, the bytes, then NUL
    String,
}

impl Primitive {
    /// The primitive named by an LCM type token, if it is one.
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "int8_t" => Self::Int8,
            "int16_t" => Self::Int16,
            "int32_t" => Self::Int32,
            "int64_t" => Self::Int64,
            "float" => Self::Float,
            "double" => Self::Double,
            "boolean" => Self::Boolean,
            "byte" => Self::Byte,
            "string" => Self::String,
            _ => return None,
        })
    }

    /// The LCM spelling, which the fingerprint hashes.
    pub fn lcm_name(self) -> &'static str {
        match self {
            Self::Int8 => "int8_t",
            Self::Int16 => "int16_t",
            Self::Int32 => "int32_t",
            Self::Int64 => "int64_t",
            Self::Float => "float",
            Self::Double => "double",
            Self::Boolean => "boolean",
            Self::Byte => "byte",
            Self::String => "string",
        }
    }

    /// Whether this type may size an array dimension or be a `const`.
    pub fn is_integer(self) -> bool {
        matches!(self, Self::Int8 | Self::Int16 | Self::Int32 | Self::Int64)
    }

    /// The fewest bytes one value takes on the wire.
    pub fn min_wire_size(self) -> usize {
        match self {
            Self::Int8 | Self::Boolean | Self::Byte => 1,
            Self::Int16 => 2,
            Self::Int32 | Self::Float => 4,
            Self::Int64 | Self::Double => 8,
            Self::String => 5,
        }
    }
}

/// A member's type: a primitive or another struct, by full name (`package.name`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TypeRef {
    /// A primitive.
    Primitive(Primitive),
    /// A struct, by its full name.
    Struct(String),
}

/// One array dimension.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Dim {
    /// A constant size, with the token text the fingerprint hashes.
    Const(usize, String),
    /// The size is the value of an earlier integer member of the same struct.
    Var(String),
}

impl Dim {
    /// The dimension token as written, e.g. `"4"` or `"njoints"`.
    pub fn text(&self) -> &str {
        match self {
            Dim::Const(_, t) => t,
            Dim::Var(t) => t,
        }
    }
}

/// One encoded member of a struct.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Member {
    /// Its name.
    pub name: String,
    /// Its element type.
    pub ty: TypeRef,
    /// Array dimensions, outermost first; empty for a scalar.
    pub dims: Vec<Dim>,
    /// The comment lines written just above it, if any (becomes the Rust doc).
    pub doc: Vec<String>,
}

/// A `const` member: neither encoded nor hashed.
#[derive(Debug, Clone, PartialEq)]
pub struct Constant {
    /// Its name.
    pub name: String,
    /// Its type (an integer, `float` or `double`).
    pub ty: Primitive,
    /// The value as written.
    pub value: String,
    /// The comment lines written just above it.
    pub doc: Vec<String>,
}

/// An LCM struct definition.
#[derive(Debug, Clone, PartialEq)]
pub struct Struct {
    /// The package (may be empty).
    pub package: String,
    /// The short name, e.g. `vec3_t`.
    pub name: String,
    /// Encoded members in declaration order.
    pub members: Vec<Member>,
    /// Constants.
    pub constants: Vec<Constant>,
    /// The comment lines written just above the struct.
    pub doc: Vec<String>,
}

impl Struct {
    /// `package.name`, or `name` without a package.
    pub fn full_name(&self) -> String {
        if self.package.is_empty() {
            self.name.clone()
        } else {
            format!("{}.{}", self.package, self.name)
        }
    }
}
