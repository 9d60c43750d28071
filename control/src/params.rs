//! Parameter checks shared by every parameter struct of the crate.
//!
//! Each parameter struct ([`SsaParams`](crate::ssa::SsaParams),
//! [`CfsParams`](crate::cfs::CfsParams), [`PredictConfig`](crate::predict::PredictConfig),
//! [`CellConfig`](crate::cell::CellConfig), …) has one `validate()` that reports **every**
//! problem at once as a [`ParamErrors`] list. Each [`ParamError`] names its key path in the
//! struct's own serde form (`d_min`, `radii.wrist`, `q_weights[2]`); a struct that holds another
//! one nests the inner list under the field name (`ssa.d_min`), so a configuration file that
//! embeds these structs can point at the line of the key without a second copy of the rules.
//!
//! The numeric rules are values ([`Range`], [`CountRange`]) rather than code, so a command-line
//! parser can check a flag against the very rule the struct uses and print the same range.

use std::fmt;

/// One invalid parameter: its key path and what is wrong, with the offending value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamError {
    /// Key path in the serde form of the struct that was validated, e.g. `d_min`,
    /// `radii.wrist`, `q_weights[2]`, or `ssa.d_min` once nested.
    pub key: String,
    /// What is wrong, e.g. `must be > 0, got -0.1`.
    pub message: String,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

/// Every problem one `validate()` found, in field order. Empty means valid; use
/// [`ParamErrors::into_result`] to turn it into a `Result`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ParamErrors(Vec<ParamError>);

impl ParamErrors {
    /// No problems yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// A list of one problem.
    pub fn one(key: impl Into<String>, message: impl Into<String>) -> Self {
        let mut e = Self::new();
        e.push(key, message);
        e
    }

    /// Records a problem with `key`.
    pub fn push(&mut self, key: impl Into<String>, message: impl Into<String>) {
        self.0.push(ParamError {
            key: key.into(),
            message: message.into(),
        });
    }

    /// Records a problem unless `v` is in `range` (finite values only).
    pub fn check(&mut self, key: &str, v: f64, range: Range) {
        if let Err(message) = range.check(v) {
            self.push(key, message);
        }
    }

    /// Records a problem unless the count `v` is in `range`.
    pub fn check_count(&mut self, key: &str, v: u64, range: CountRange) {
        if let Err(message) = range.check(v) {
            self.push(key, message);
        }
    }

    /// Adds the problems of a nested struct under `prefix` (`d_min` becomes `ssa.d_min`).
    pub fn nest(&mut self, prefix: &str, inner: Result<(), ParamErrors>) {
        if let Err(inner) = inner {
            self.0.extend(inner.0.into_iter().map(|e| ParamError {
                key: format!("{prefix}.{}", e.key),
                message: e.message,
            }));
        }
    }

    /// Whether nothing was found.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// How many problems were found.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// The problems, in the order found.
    pub fn iter(&self) -> std::slice::Iter<'_, ParamError> {
        self.0.iter()
    }

    /// The keys at fault, in order (convenient in tests and summaries).
    pub fn keys(&self) -> Vec<&str> {
        self.0.iter().map(|e| e.key.as_str()).collect()
    }

    /// `Ok(())` when empty, else `Err(self)`.
    pub fn into_result(self) -> Result<(), ParamErrors> {
        if self.is_empty() { Ok(()) } else { Err(self) }
    }
}

impl IntoIterator for ParamErrors {
    type Item = ParamError;
    type IntoIter = std::vec::IntoIter<ParamError>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.into_iter()
    }
}

impl<'a> IntoIterator for &'a ParamErrors {
    type Item = &'a ParamError;
    type IntoIter = std::slice::Iter<'a, ParamError>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.iter()
    }
}

/// One line: the problems separated by `; ` (an error message names each key).
impl fmt::Display for ParamErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ParamErrors {}

/// One end of a [`Range`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// No limit on this side (the value must still be finite).
    Unbounded,
    /// The limit itself is allowed.
    Inclusive(f64),
    /// The limit itself is not allowed.
    Exclusive(f64),
}

/// The allowed values of a real parameter: always finite, within the two bounds. Displayed the
/// way the messages and the annotated configuration write it: `> 0`, `≥ 0`, `in (0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower end.
    pub lo: Bound,
    /// Upper end.
    pub hi: Bound,
}

impl Range {
    /// Any finite value.
    pub const FINITE: Range = Range::new(Bound::Unbounded, Bound::Unbounded);
    /// Finite and > 0.
    pub const POSITIVE: Range = Range::new(Bound::Exclusive(0.0), Bound::Unbounded);
    /// Finite and ≥ 0.
    pub const NON_NEGATIVE: Range = Range::new(Bound::Inclusive(0.0), Bound::Unbounded);
    /// A fraction in (0, 1].
    pub const FRACTION: Range = Range::new(Bound::Exclusive(0.0), Bound::Inclusive(1.0));

    /// The range between `lo` and `hi`.
    pub const fn new(lo: Bound, hi: Bound) -> Self {
        Self { lo, hi }
    }

    /// Whether `v` is finite and within both bounds.
    pub fn contains(&self, v: f64) -> bool {
        let lo = match self.lo {
            Bound::Unbounded => true,
            Bound::Inclusive(l) => v >= l,
            Bound::Exclusive(l) => v > l,
        };
        let hi = match self.hi {
            Bound::Unbounded => true,
            Bound::Inclusive(h) => v <= h,
            Bound::Exclusive(h) => v < h,
        };
        v.is_finite() && lo && hi
    }

    /// `Ok` when `v` is in range, else the message `must be > 0, got -0.1`.
    pub fn check(&self, v: f64) -> Result<(), String> {
        if self.contains(v) {
            Ok(())
        } else {
            Err(format!("must be {self}, got {v}"))
        }
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.lo, self.hi) {
            (Bound::Unbounded, Bound::Unbounded) => f.write_str("finite"),
            (Bound::Inclusive(l), Bound::Unbounded) => write!(f, "≥ {l}"),
            (Bound::Exclusive(l), Bound::Unbounded) => write!(f, "> {l}"),
            (Bound::Unbounded, Bound::Inclusive(h)) => write!(f, "≤ {h}"),
            (Bound::Unbounded, Bound::Exclusive(h)) => write!(f, "< {h}"),
            (lo, hi) => {
                let (open, l) = match lo {
                    Bound::Inclusive(l) => ('[', l),
                    Bound::Exclusive(l) => ('(', l),
                    Bound::Unbounded => unreachable!("matched above"),
                };
                let (close, h) = match hi {
                    Bound::Inclusive(h) => (']', h),
                    Bound::Exclusive(h) => (')', h),
                    Bound::Unbounded => unreachable!("matched above"),
                };
                write!(f, "in {open}{l}, {h}{close}")
            }
        }
    }
}

/// The allowed values of a count: `min..=max`, displayed `in [1, 16]` (or `≥ 1` without an
/// upper limit).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CountRange {
    /// Smallest allowed value.
    pub min: u64,
    /// Largest allowed value (`u64::MAX`: no limit).
    pub max: u64,
}

impl CountRange {
    /// `min..=max`.
    pub const fn new(min: u64, max: u64) -> Self {
        Self { min, max }
    }

    /// At least `min`, no upper limit.
    pub const fn at_least(min: u64) -> Self {
        Self { min, max: u64::MAX }
    }

    /// Whether `v` is allowed.
    pub fn contains(&self, v: u64) -> bool {
        (self.min..=self.max).contains(&v)
    }

    /// `Ok` when `v` is allowed, else the message `must be in [1, 16], got 17`.
    pub fn check(&self, v: u64) -> Result<(), String> {
        if self.contains(v) {
            Ok(())
        } else {
            Err(format!("must be {self}, got {v}"))
        }
    }
}

impl fmt::Display for CountRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.max == u64::MAX {
            write!(f, "≥ {}", self.min)
        } else {
            write!(f, "in [{}, {}]", self.min, self.max)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_read_as_the_documentation_writes_them() {
        assert_eq!(Range::POSITIVE.to_string(), "> 0");
        assert_eq!(Range::NON_NEGATIVE.to_string(), "≥ 0");
        assert_eq!(Range::FRACTION.to_string(), "in (0, 1]");
        assert_eq!(
            Range::new(Bound::Inclusive(0.0), Bound::Exclusive(2.0)).to_string(),
            "in [0, 2)"
        );
        assert_eq!(Range::FINITE.to_string(), "finite");
        assert_eq!(CountRange::new(1, 16).to_string(), "in [1, 16]");
        assert_eq!(CountRange::at_least(1).to_string(), "≥ 1");
    }

    #[test]
    fn ranges_reject_the_bounds_they_exclude_and_every_non_finite_value() {
        let r = Range::new(Bound::Inclusive(0.0), Bound::Exclusive(2.0));
        assert!(r.contains(0.0) && r.contains(1.999));
        assert!(!r.contains(2.0) && !r.contains(-1e-12));
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(!Range::FINITE.contains(v), "{v}");
            assert!(!Range::NON_NEGATIVE.contains(v), "{v}");
        }
        assert_eq!(
            Range::POSITIVE.check(-0.1),
            Err("must be > 0, got -0.1".into())
        );
        assert_eq!(
            CountRange::new(1, 16).check(17),
            Err("must be in [1, 16], got 17".into())
        );
        assert!(CountRange::new(1, 16).check(16).is_ok());
    }

    #[test]
    fn errors_are_collected_and_nested_under_their_field() {
        let mut inner = ParamErrors::new();
        inner.check("d_min", -0.1, Range::POSITIVE);
        inner.check("eta", 0.3, Range::POSITIVE);
        inner.check("k_phi", f64::NAN, Range::NON_NEGATIVE);
        let mut outer = ParamErrors::new();
        outer.check_count("past", 0, CountRange::new(1, 16));
        outer.nest("ssa", inner.into_result());
        outer.nest("cfs", Ok(()));
        assert_eq!(outer.keys(), ["past", "ssa.d_min", "ssa.k_phi"]);
        assert_eq!(
            outer.to_string(),
            "past: must be in [1, 16], got 0; ssa.d_min: must be > 0, got -0.1; \
             ssa.k_phi: must be ≥ 0, got NaN"
        );
        assert!(ParamErrors::new().into_result().is_ok());
    }
}
