//! Quantization (`DESIGN.md` section 6, the study's Section 4.1.1).
//!
//! `minPixel = max(I) / 10^(tau/20)`; the nQ boundaries are
//! `linspace(minPixel, max(I), nQ)`; level 1 lies below the floor, levels 2..nQ are
//! the linear bins above it; a pixel on a boundary takes the level above it and the
//! maximum takes nQ. An all-zero image quantizes to all level 1.
//!
//! Fixed point: the pack stores the floor ratio `10^(-tau/20)` as U32.32 in a `u64`
//! (rounded down by the host, `atr_model::units::floor_ratio_q32`). The boundaries
//! `b_q = b_1 + (q-1) (M - b_1) / (nQ - 1)` are exact rationals of the integer
//! maximum `M`; since pixels are integers, a pixel reaches level `q + 1` exactly when
//! `I >= ceil(b_q)`, so the core turns the boundaries into integer thresholds once per image (u64 arithmetic, no rounding
//! error beyond the stored ratio) and each pixel's level is `1 + #{q : I >= t_q}`.

/// The smallest number of levels.
pub const MIN_LEVELS: u8 = 2;
/// The largest number of levels.
pub const MAX_LEVELS: u8 = 16;

/// What quantization saw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct QuantizeInfo {
    /// The image maximum.
    pub max: u16,
    /// The integer thresholds `t_1..t_{nQ-1}` (unused entries are `u32::MAX`).
    pub thresholds: [u32; MAX_LEVELS as usize - 1],
}

impl QuantizeInfo {
    /// Whether the image was all zero (then every pixel is level 1).
    pub fn is_zero(&self) -> bool {
        self.max == 0
    }
}

/// Integer thresholds for an image whose maximum is `max`: level `q + 1` needs
/// `I >= t_q`. `n_levels` is clamped into `2..=16`; `floor_q32` above 1.0 is
/// clamped to 1.0.
pub fn thresholds(max: u16, n_levels: u8, floor_q32: u64) -> QuantizeInfo {
    let n = n_levels.clamp(MIN_LEVELS, MAX_LEVELS);
    let mut t = [u32::MAX; MAX_LEVELS as usize - 1];
    if max > 0 {
        let steps = u64::from(n.wrapping_sub(1)); // 1..=15
        let m = u64::from(max);
        let floor = floor_q32.min(1 << 32);
        // b1 and M in units of 2^-32: b1 = M * ratio <= 2^48.
        let b1 = m.wrapping_mul(floor);
        let span = (m << 32).wrapping_sub(b1); // >= 0 because floor <= 1
        let den = steps << 32;
        for (q, slot) in t.iter_mut().take(n.wrapping_sub(1) as usize).enumerate() {
            // t_q = ceil((b1 * steps + q * span) / (2^32 * steps)); < 2^53, no overflow.
            let num = b1.wrapping_mul(steps).wrapping_add((q as u64).wrapping_mul(span));
            let ceil = num.div_ceil(den);
            *slot = ceil as u32;
        }
    }
    QuantizeInfo { max, thresholds: t }
}

/// Quantizes `image` into `levels` (values `1..=n_levels`), one byte per pixel.
/// A short `levels` is filled as far as it goes.
///
/// ```
/// use atr_core::quantize::quantize;
/// // tau = 20 dB: floor = max / 10 = 10; boundaries 10, 40, 70, 100 for nQ = 4.
/// let floor = 429_496_729u64; // floor(0.1 * 2^32): tau = 20 dB
/// let img = [0u16, 9, 10, 39, 40, 69, 70, 99, 100];
/// let mut lv = [0u8; 9];
/// let info = quantize(&img, 4, floor, &mut lv);
/// assert_eq!(info.max, 100);
/// assert_eq!(lv, [1, 1, 2, 2, 3, 3, 4, 4, 4]);
/// ```
pub fn quantize(image: &[u16], n_levels: u8, floor_q32: u64, levels: &mut [u8]) -> QuantizeInfo {
    let max = image.iter().copied().max().unwrap_or(0);
    let info = thresholds(max, n_levels, floor_q32);
    // Thresholds never exceed the maximum, so they fit the pixels' u16.
    let mut t = [u16::MAX; MAX_LEVELS as usize - 1];
    for (d, &s) in t.iter_mut().zip(info.thresholds.iter()) {
        *d = u16::try_from(s).unwrap_or(u16::MAX);
    }
    let n_t = n_levels.clamp(MIN_LEVELS, MAX_LEVELS).wrapping_sub(1) as usize;
    // Fixed threshold counts unroll and vectorise; nQ = 2, 4, 8, 16 are the study's.
    match n_t {
        1 => levels_k::<1>(image, &t, levels),
        3 => levels_k::<3>(image, &t, levels),
        7 => levels_k::<7>(image, &t, levels),
        15 => levels_k::<15>(image, &t, levels),
        _ => {
            let t = t.get(..n_t).unwrap_or(&[]);
            for (lv, &px) in levels.iter_mut().zip(image.iter()) {
                let above = t.iter().fold(0u8, |acc, &th| acc.wrapping_add(u8::from(px >= th)));
                *lv = above.wrapping_add(1);
            }
        }
    }
    info
}

/// Levels with the first `K` thresholds of `t`.
fn levels_k<const K: usize>(image: &[u16], t: &[u16; MAX_LEVELS as usize - 1], levels: &mut [u8]) {
    let Some(t) = t.first_chunk::<K>() else { return };
    for (lv, &px) in levels.iter_mut().zip(image.iter()) {
        let mut l = 1u8;
        for &th in t {
            l = l.wrapping_add(u8::from(px >= th));
        }
        *lv = l;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `floor(10^(-20/20) * 2^32)`: the floor ratio of tau = 20 dB as the host
    /// writes it (atr-model's `floor_ratio_q32(20.0)`, tested there).
    const FLOOR_20DB: u64 = 429_496_729;

    fn q(img: &[u16], n: u8) -> Vec<u8> {
        let mut lv = vec![0u8; img.len()];
        quantize(img, n, FLOOR_20DB, &mut lv);
        lv
    }

    #[test]
    fn all_zero_is_level_one() {
        assert_eq!(q(&[0; 10], 4), vec![1; 10]);
    }

    #[test]
    fn saturated_image_is_all_top_level() {
        assert_eq!(q(&[u16::MAX; 10], 16), vec![16; 10]);
        let lv = q(&[u16::MAX, 0, 6553, 6554], 2);
        assert_eq!(lv, vec![2, 1, 1, 2]); // floor = 6553.5
    }

    #[test]
    fn max_takes_top_level_for_every_nq() {
        for n in 2..=16u8 {
            let lv = q(&[1, 2, 3, 1000], n);
            assert_eq!(lv[3], n);
            assert!(lv.iter().all(|&l| (1..=n).contains(&l)));
        }
    }

    #[test]
    fn monotone_in_brightness() {
        let img: Vec<u16> = (0..2000).map(|v| (v * 31) as u16).collect();
        for n in [2u8, 4, 8, 16] {
            let lv = q(&img, n);
            for w in lv.windows(2) {
                assert!(w[0] <= w[1]);
            }
        }
    }

    #[test]
    fn matches_float_boundaries() {
        let img: Vec<u16> = (0..=1000).collect();
        for n in [2u8, 3, 4, 8, 16] {
            let lv = q(&img, n);
            let max = 1000.0f64;
            // The same floor ratio the core uses (0.1 rounded to U32.32).
            let b1 = max * FLOOR_20DB as f64 / 4294967296.0;
            let step = (max - b1) / f64::from(n - 1);
            for (i, &l) in lv.iter().enumerate() {
                let x = i as f64;
                let expect = if x < b1 {
                    1
                } else {
                    (2.0 + ((x - b1) / step).floor()).min(f64::from(n)) as u8
                };
                assert_eq!(l, expect, "pixel {i}, nQ {n}");
            }
        }
    }
}
