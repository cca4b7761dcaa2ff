//! Poses: azimuths in integer millidegrees, wrapped into `[0, 360)`, and the pose
//! bins of `DESIGN.md` section 6.

/// Millidegrees in a full turn.
pub const FULL_TURN_MDEG: u32 = 360_000;

/// An azimuth in millidegrees, always wrapped into `[0, 360_000)`.
///
/// ```
/// use atr_core::Pose;
/// assert_eq!(Pose::from_millidegrees(-1_000).millidegrees(), 359_000);
/// assert_eq!(Pose::from_millidegrees(725_500).millidegrees(), 5_500);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Pose {
    mdeg: u32,
}

impl Pose {
    /// A pose from any millidegree value; negative values and values of a turn or
    /// more wrap (Euclidean remainder).
    pub const fn from_millidegrees(mdeg: i64) -> Self {
        // rem_euclid by a positive constant cannot overflow and lands in [0, 360_000).
        let wrapped = mdeg.rem_euclid(FULL_TURN_MDEG as i64);
        Self { mdeg: wrapped as u32 }
    }

    /// The wrapped pose in millidegrees, `0..360_000`.
    pub const fn millidegrees(self) -> u32 {
        self.mdeg
    }

    /// The bin `floor(pose / bin)` for bins of `bin_mdeg` millidegrees; `bin_mdeg`
    /// is at least 1 in a validated pack (0 gives bin 0).
    pub const fn bin(self, bin_mdeg: u32) -> u32 {
        match self.mdeg.checked_div(bin_mdeg) {
            Some(b) => b,
            None => 0,
        }
    }
}

/// Number of bins `ceil(360 / b)` for bins of `bin_mdeg` millidegrees (0 for 0).
pub const fn bin_count(bin_mdeg: u32) -> u32 {
    match FULL_TURN_MDEG.checked_div(bin_mdeg) {
        Some(q) => {
            if FULL_TURN_MDEG.is_multiple_of(bin_mdeg) {
                q
            } else {
                q.saturating_add(1)
            }
        }
        None => 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_negative_and_large() {
        assert_eq!(Pose::from_millidegrees(0).millidegrees(), 0);
        assert_eq!(Pose::from_millidegrees(359_900).millidegrees(), 359_900);
        assert_eq!(Pose::from_millidegrees(360_000).millidegrees(), 0);
        assert_eq!(Pose::from_millidegrees(-100).millidegrees(), 359_900);
        assert!(Pose::from_millidegrees(i64::MIN).millidegrees() < 360_000);
    }

    #[test]
    fn bins_are_half_open() {
        assert_eq!(Pose::from_millidegrees(9_999).bin(10_000), 0);
        assert_eq!(Pose::from_millidegrees(10_000).bin(10_000), 1);
        assert_eq!(Pose::from_millidegrees(359_999).bin(10_000), 35);
        assert_eq!(bin_count(10_000), 36);
        assert_eq!(bin_count(40_000), 9);
        assert_eq!(bin_count(7_000), 52);
        assert_eq!(bin_count(0), 0);
    }
}
