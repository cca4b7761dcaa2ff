//! Exact inline replacements for library calls on the hot paths (the baseline
//! x86-64 target has no rounding instruction, so `f64::round` is a call into libm).

/// `y.round()` (half away from zero, sign of zero kept), the same bits, inline: on the
/// baseline x86-64 target `f64::round` is a library call (a tenth of a SAL look's
/// preparation, and a fixed cost of every IG point-spread row). Below 2^52 in
/// magnitude, `(|y| + 2^52) - 2^52` is `|y|` rounded to the nearest integer, ties to
/// even, exactly; a tie rounded down is then moved up. Larger values, infinities and
/// NaN are their own `round`.
#[inline]
pub(crate) fn round(y: f64) -> f64 {
    const BIG: f64 = 4_503_599_627_370_496.0; // 2^52
    let a = y.abs();
    // Written so that NaN takes the library path too.
    if a < BIG {
        let r = (a + BIG) - BIG;
        let r = if a - r == 0.5 { r + 1.0 } else { r };
        return r.copysign(y);
    }
    y.round()
}

/// A `u64` whose unsigned order is [`f64::total_cmp`]'s order of `x`.
#[inline(always)]
pub(crate) fn order_key(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 { !b } else { b | 1 << 63 }
}

/// The inverse of [`order_key`].
#[inline(always)]
pub(crate) fn f64_of_key(k: u64) -> f64 {
    f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k })
}

/// Test values of every magnitude: `n` xorshift draws in (-1/2, 1/2), scaled in turn by
/// 1, 7, 1e3, 6e7 and 1e16.
#[cfg(test)]
pub(crate) fn spread_values(n: usize) -> impl Iterator<Item = f64> {
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    (0..n).map(move |i| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let u = (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        u * [1.0, 7.0, 1e3, 6e7, 1e16][i % 5]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `round` is `f64::round` bit for bit, on specials, ties and their
    /// neighbours, and random values of every magnitude.
    #[test]
    fn inline_round_is_f64_round() {
        let specials = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -2.5,
            0.499_999_999_999_999_94,
            -0.499_999_999_999_999_94,
            4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            -9.3e18,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
        ];
        for &y in &specials {
            assert_eq!(round(y).to_bits(), y.round().to_bits(), "round({y:e})");
        }
        // Ties and their neighbours.
        for k in -3000i32..3000 {
            let t = f64::from(k) + 0.5;
            for y in [t, t.next_down(), t.next_up(), t * 1e9 + 0.5] {
                assert_eq!(round(y).to_bits(), y.round().to_bits(), "round({y:e})");
            }
        }
        for y in spread_values(200_000) {
            assert_eq!(round(y).to_bits(), y.round().to_bits(), "round({y:e})");
        }
    }
}
