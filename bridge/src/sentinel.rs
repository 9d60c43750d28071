//! Finite stand-ins for the telemetry values the cell keeps as infinities: before the first
//! human observation its age is ∞, with no human the minimum distance is ∞ and the largest
//! safety index −∞, before the first controller state the state age is ∞. JSON, Python's
//! `rostopic echo`, most plotting tools and many lab scripts choke on or silently mishandle
//! non-finite floats, so no LCM or ROS message serocs sends carries one; each such field has a
//! documented sentinel instead (docs/lcm.md, docs/ros1.md), the same value on both.
//!
//! The sentinels err on the side of safety: an unknown distance that is not "no human" (NaN,
//! −∞) is sent as contact, an unknown safety index as fully active.

/// Age of a value that has not arrived yet (human observation, controller state), s.
pub const NO_AGE: f64 = -1.0;
/// Minimum robot–human distance while no human is known, m (LCM
/// `safety_t.NO_HUMAN_DISTANCE`): farther than any cell, so `d < d_min` tests stay false.
pub const NO_HUMAN_DISTANCE: f64 = 1000.0;
/// Largest safety index while no human is known (LCM `safety_t.NO_HUMAN_PHI`): below any
/// index a human inside [`NO_HUMAN_DISTANCE`] gives.
pub const NO_HUMAN_PHI: f64 = -1.0e6;

/// An age, s: [`NO_AGE`] when it is not finite (nothing has arrived).
pub fn age(x: f64) -> f64 {
    if x.is_finite() { x } else { NO_AGE }
}

/// A minimum distance, m: +∞ (no human) is [`NO_HUMAN_DISTANCE`]; NaN or −∞ (not computable)
/// is `-NO_HUMAN_DISTANCE`, i.e. contact.
pub fn distance(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else if x == f64::INFINITY {
        NO_HUMAN_DISTANCE
    } else {
        -NO_HUMAN_DISTANCE
    }
}

/// A safety index: −∞ (no human) is [`NO_HUMAN_PHI`]; NaN or +∞ is `-NO_HUMAN_PHI`, i.e. the
/// constraint fully active.
pub fn phi(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else if x == f64::NEG_INFINITY {
        NO_HUMAN_PHI
    } else {
        -NO_HUMAN_PHI
    }
}

/// Any other value: itself when finite, else 0. The cell fills these fields with finite values
/// (validity flags such as `prediction.valid` say whether they mean anything); the guard
/// keeps the wire finite should one ever not be.
pub fn finite(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn infinities_become_their_sentinels_and_unknowns_err_towards_safety() {
        assert_eq!(age(f64::INFINITY), NO_AGE);
        assert_eq!(age(0.25), 0.25);
        assert_eq!(distance(f64::INFINITY), NO_HUMAN_DISTANCE);
        assert_eq!(distance(f64::NAN), -NO_HUMAN_DISTANCE);
        assert_eq!(distance(-0.1), -0.1);
        assert_eq!(phi(f64::NEG_INFINITY), NO_HUMAN_PHI);
        assert_eq!(phi(f64::NAN), -NO_HUMAN_PHI);
        assert_eq!(finite(f64::NAN), 0.0);
        assert_eq!(finite(-2.0), -2.0);
    }
}
