//! How a stage's applied stress goes from its start to its target over the ramp time.
//!
//! The paper loads "quasistatic and monotonically" (Sec. III B) without saying how the rate
//! starts and stops. A linear ramp stops abruptly: the strain rate jumps to zero at the ramp's
//! end and the sample rings down through its relaxation. A smooth ramp, (1 − cos πs)/2, starts
//! and ends at zero rate, with the same mean rate and a peak rate π/2 times the linear one.
//! `docs/probe.md` has what each does to the friction at the Coulomb cap and to the probe.

use serde::{Deserialize, Serialize};

use crate::math::Real;

/// The ramp's profile, a scene setting (`numerics.ramp`), applied to every ramp of the run:
/// the stages, the failure search's drives and the probe's load and unload.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RampProfile {
    /// Constant rate: the fraction of the way is s (s = elapsed / ramp time).
    #[default]
    Linear,
    /// Rate zero at both ends: (1 − cos πs)/2.
    Smooth,
}

impl RampProfile {
    /// The scene-file name.
    pub fn name(&self) -> &'static str {
        match self {
            RampProfile::Linear => "linear",
            RampProfile::Smooth => "smooth",
        }
    }

    /// The fraction of the way from start to target at s ∈ [0, 1] of the ramp time.
    #[inline]
    pub fn fraction(&self, s: Real) -> Real {
        match self {
            RampProfile::Linear => s,
            RampProfile::Smooth => 0.5 * (1.0 - (std::f64::consts::PI * s).cos()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_profiles_go_from_start_to_target_monotonically() {
        for p in [RampProfile::Linear, RampProfile::Smooth] {
            assert_eq!(p.fraction(0.0), 0.0);
            assert!((p.fraction(1.0) - 1.0).abs() < 1e-15);
            let mut last = 0.0;
            for k in 1..=100 {
                let f = p.fraction(k as Real / 100.0);
                assert!(f > last, "{} not increasing at {k}", p.name());
                last = f;
            }
        }
    }

    #[test]
    fn the_smooth_ramp_starts_and_stops_at_zero_rate() {
        let p = RampProfile::Smooth;
        let h = 1e-6;
        let rate = |s: Real| (p.fraction(s + h) - p.fraction(s - h)) / (2.0 * h);
        assert!(rate(h).abs() < 1e-5 && rate(1.0 - h).abs() < 1e-5);
        // The peak rate, at the middle, is π/2 times the linear ramp's.
        assert!((rate(0.5) - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
    }
}
