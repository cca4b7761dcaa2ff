//! Host units into the core's integer formats: what the host rounds once so the
//! core never sees a float (the rounding column of the Q-format table in
//! `atr-core/Q_FORMATS.md`).

use atr_core::Pose;

/// The U32.32 floor ratio `10^(-tau/20)` for `tau` in dB, as a pack's
/// `floor_q32` stores it. Rounded down, so a floor that is exact in decimal
/// (tau = 20 dB gives max / 10) never moves above its exact value; `tau <= 0`
/// gives 1.0 (`1 << 32`).
pub fn floor_ratio_q32(tau_db: f64) -> u64 {
    let r = 10f64.powf(-tau_db.max(0.0) / 20.0);
    (r * 4_294_967_296.0).floor() as u64
}

/// Poses in degrees, for host code: [`atr_core::Pose`] itself holds integer
/// millidegrees only.
///
/// ```
/// use atr_core::Pose;
/// use atr_model::units::PoseDegrees;
/// assert_eq!(Pose::from_degrees(-0.5).unwrap().millidegrees(), 359_500);
/// assert_eq!(Pose::from_millidegrees(1_250).degrees(), 1.25);
/// ```
pub trait PoseDegrees: Sized {
    /// A pose from degrees, rounded half away from zero to the nearest
    /// millidegree, then wrapped. A non-finite value (or one beyond 10^12
    /// degrees) gives `None`.
    fn from_degrees(deg: f64) -> Option<Self>;
    /// The pose in degrees.
    fn degrees(self) -> f64;
}

impl PoseDegrees for Pose {
    fn from_degrees(deg: f64) -> Option<Self> {
        if !deg.is_finite() || deg.abs() > 1e12 {
            return None;
        }
        Some(Self::from_millidegrees((deg * 1000.0).round() as i64))
    }

    fn degrees(self) -> f64 {
        f64::from(self.millidegrees()) / 1000.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degrees_round_half_away_and_wrap() {
        assert_eq!(Pose::from_degrees(-0.0004).unwrap().millidegrees(), 0);
        assert_eq!(Pose::from_degrees(359.9).unwrap().millidegrees(), 359_900);
        assert_eq!(Pose::from_degrees(-0.0005).unwrap().millidegrees(), 359_999);
        assert_eq!(Pose::from_degrees(720.0015).unwrap().millidegrees(), 2);
        assert_eq!(Pose::from_degrees(f64::NAN), None);
        assert_eq!(Pose::from_degrees(f64::INFINITY), None);
        assert_eq!(Pose::from_millidegrees(359_999).degrees(), 359.999);
    }

    #[test]
    fn floor_ratio_rounds_down() {
        // 0.1 * 2^32 = 429496729.6: the core's quantize tests use 429_496_729.
        assert_eq!(floor_ratio_q32(20.0), 429_496_729);
        assert_eq!(floor_ratio_q32(0.0), 1 << 32);
        assert_eq!(floor_ratio_q32(-3.0), 1 << 32);
        assert_eq!(floor_ratio_q32(40.0), 42_949_672);
    }
}
