//! Value parsers for numeric command-line flags: each number is checked against its range
//! while the arguments are parsed, so a bad one is a usage error naming the flag and the
//! accepted range (`invalid value '-0.01' for '--noise <METRES>': must be in [0, 1], got
//! -0.01`, exit code 2) before any work starts, and never a panic later. Where a flag sets a
//! parameter of the control crate or a configuration key, the range is that parameter's own
//! ([`Range`] values exported next to the rule), not a copy.

use serocs_control::params::{Bound, CountRange, Range};

/// A real number in `range` (finite), e.g. `value_parser = arg::real(Range::POSITIVE)`.
pub(crate) fn real(range: Range) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync {
    move |s| {
        let v = number(s)?;
        range.check(v)?;
        Ok(v)
    }
}

/// A real number > 0, where `inf` is allowed and means "no limit" (`replay --speed inf`:
/// as fast as the sinks take it).
pub(crate) fn positive_or_inf(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be > 0 (inf: no waiting), got {v}"))
    }
}

/// A whole number in `range`, e.g. `value_parser = arg::count::<u32>(CountRange::new(1, 1000))`.
pub(crate) fn count<T>(
    range: CountRange,
) -> impl Fn(&str) -> Result<T, String> + Clone + Send + Sync
where
    T: TryFrom<u64>,
{
    move |s| {
        let v: u64 = s
            .trim()
            .parse()
            .map_err(|_| format!("`{s}` is not a whole number ≥ 0"))?;
        range.check(v)?;
        T::try_from(v).map_err(|_| format!("{v} is too large"))
    }
}

fn number(s: &str) -> Result<f64, String> {
    s.trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))
}

/// `[lo, hi]`.
pub(crate) const fn closed(lo: f64, hi: f64) -> Range {
    Range::new(Bound::Inclusive(lo), Bound::Inclusive(hi))
}

/// `(lo, hi]`.
pub(crate) const fn open_closed(lo: f64, hi: f64) -> Range {
    Range::new(Bound::Exclusive(lo), Bound::Inclusive(hi))
}

/// Sample or frame rates of recorded or synthetic data, Hz: (0, 1000] (trackers run at
/// 15–120 Hz; beyond 1 kHz a rate is a typo, and the windows it makes would span microseconds).
pub(crate) const DATA_RATE_HZ: Range = open_closed(0.0, 1000.0);

/// Accepts only `name:=value` ROS arguments (remappings, `__name:=`, …) as positionals, for
/// the commands that start a ROS node (`run`, `replay`).
pub(crate) fn ros_arg(s: &str) -> Result<String, String> {
    if s.contains(":=") {
        Ok(s.to_string())
    } else {
        Err(format!("`{s}` is not a ROS argument (name:=value)"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_outside_their_range_name_the_range() {
        let p = real(closed(0.0, 1.0));
        assert_eq!(p("0.5"), Ok(0.5));
        assert_eq!(p("-0.01"), Err("must be in [0, 1], got -0.01".into()));
        assert_eq!(p("NaN"), Err("must be in [0, 1], got NaN".into()));
        assert_eq!(p("inf"), Err("must be in [0, 1], got inf".into()));
        assert_eq!(p("fast"), Err("`fast` is not a number".into()));
        let c = count::<u32>(CountRange::new(1, 1000));
        assert_eq!(c("20"), Ok(20));
        assert_eq!(c("0"), Err("must be in [1, 1000], got 0".into()));
        assert!(c("-3").is_err());
        let big = count::<u8>(CountRange::at_least(1));
        assert_eq!(big("300"), Err("300 is too large".into()));
        assert_eq!(positive_or_inf("inf"), Ok(f64::INFINITY));
        assert!(positive_or_inf("0").is_err());
        assert!(positive_or_inf("NaN").is_err());
    }
}
