//! # serocs-lcm-gen
//!
//! The small code generator behind `serocs-lcm-types`: it reads LCM type definitions (`.lcm`
//! files), computes each type's fingerprint with lcm-gen's algorithm, and emits Rust structs with
//! their encode/decode. It runs from `lcm_types/build.rs`, so the `.lcm` files stay the only source
//! of truth and no type is written by hand.
//!
//! Why not an existing crate: the Rust LCM crates are either bindings to C liblcm or hash scalar
//! nested structs wrongly (see `/docs/lcm.md`), so real peers would reject their messages.
//!
//! Pipeline: [`parse::parse_file`] → [`ast::Struct`]s → [`hash::Fingerprints`] → [`emit::emit_rust`].
//! [`ros1`] adds each type's ROS 1 form (definition, md5sum, serialisation) so the telemetry
//! can be recorded into MCAP on the `ros1` profile.

pub mod ast;
pub mod emit;
pub mod hash;
pub mod parse;
pub mod ros1;

pub use ast::{Dim, Member, Primitive, Struct, TypeRef};
pub use emit::emit_rust;
pub use hash::{Fingerprints, base_hash};
pub use parse::{ParseError, parse_file};
pub use ros1::{Ros1Schema, ros1_type_name};

/// Parses every `.lcm` source and emits one Rust module text for all their types.
///
/// `sources` are `(file name, text)` pairs; the file name only appears in error messages. The
/// emitted code refers to the runtime as `runtime_path` (e.g. `::serocs_lcm_types`).
pub fn generate(sources: &[(&str, &str)], runtime_path: &str) -> Result<String, GenError> {
    let mut structs = Vec::new();
    for (name, text) in sources {
        structs.extend(parse_file(name, text)?);
    }
    let prints = Fingerprints::compute(&structs)?;
    Ok(emit_rust(&structs, &prints, runtime_path))
}

/// Why generation failed.
#[derive(Debug)]
pub enum GenError {
    /// A `.lcm` file did not parse.
    Parse(ParseError),
    /// The definitions parsed but are inconsistent (unknown type, bad dimension, duplicate).
    Semantic(String),
}

impl std::fmt::Display for GenError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GenError::Parse(e) => write!(f, "{e}"),
            GenError::Semantic(s) => write!(f, "{s}"),
        }
    }
}

impl std::error::Error for GenError {}

impl From<ParseError> for GenError {
    fn from(e: ParseError) -> Self {
        GenError::Parse(e)
    }
}
