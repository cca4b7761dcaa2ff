//! Exact inline replacements for library calls on the hot paths (the baseline
//! x86-64 target has no rounding instruction, so `f64::round` is a call into libm).

/// 2^52: below it, `(a + 2^52) - 2^52` rounds a non-negative `a` to an integer, ties
/// to even, exactly.
pub(crate) const TWO_52: f64 = 4_503_599_627_370_496.0;

/// 1.5 2^52: `(x + R) - R` rounds `|x| < 2^51` to an integer, ties to even, exactly, and
/// `R + k` holds an integer `|k| < 2^51` in its low mantissa bits.
pub(crate) const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// `a` rounded half away from zero, for `0 <= a < 2^52` (no branch): to the nearest
/// integer, ties to even, then a tie rounded down moved up. [`round`] and
/// [`sin_cos_near`]'s reduction share it.
#[inline(always)]
fn round_abs(a: f64) -> f64 {
    let r = (a + TWO_52) - TWO_52;
    r + if a - r == 0.5 { 1.0 } else { 0.0 }
}

/// The integer `k` (`|k| < 2^51`) as `f64`, exactly and without a scalar conversion:
/// the bits of [`ROUNDER`] plus `k`, less [`ROUNDER`].
#[inline(always)]
pub(crate) fn f64_of_int(k: i64) -> f64 {
    f64::from_bits(ROUNDER.to_bits().wrapping_add(k as u64)) - ROUNDER
}

/// `y.round()` (half away from zero, sign of zero kept), the same bits, inline: on the
/// baseline x86-64 target `f64::round` is a library call (a tenth of a SAL look's
/// preparation, and a fixed cost of every IG point-spread row). Below 2^52 in
/// magnitude, [`round_abs`] of `|y|` with `y`'s sign; larger values, infinities and
/// NaN are their own `round`.
#[inline]
pub(crate) fn round(y: f64) -> f64 {
    let a = y.abs();
    // Written so that NaN takes the library path too.
    if a < TWO_52 {
        return round_abs(a).copysign(y);
    }
    y.round()
}

/// [`round`] without a branch (the same bits, NaN and infinities included), for loops
/// that should run two or four lanes to a register.
#[inline(always)]
pub(crate) fn round_select(y: f64) -> f64 {
    let a = y.abs();
    let r = round_abs(a).copysign(y);
    if a < TWO_52 { r } else { y }
}

/// The bound on `|sin_cos_near(a) - a.sin_cos()|`, per component `v` (the library's),
/// is `SIN_COS_NEAR_REL |v| + SIN_COS_NEAR_TINY` over the range `sin_cos_near`
/// accepts. Its own error: the reduction by `pi / 2` is exact up to two roundings of
/// half an ulp of `r` and the 1e-37 left of the three-part `pi / 2` (times `|j| <= 4`);
/// the Taylor tails beyond `r^15` and `r^16` are below 5e-17 on `|r| <= pi / 4`, and the
/// Horner sums add about two ulps (`sin r` keeps its relative precision near 0,
/// `cos r >= 0.7`). The library's `sin_cos` is within one ulp of the true values. The
/// bound is about twice their sum; `sin_cos_near_is_within_its_bound_of_the_library`
/// checks that the measured gap is below a third of it.
pub(crate) const SIN_COS_NEAR_REL: f64 = 1e-15;

/// The absolute part of the bound on `sin_cos_near`'s gap ([`SIN_COS_NEAR_REL`]),
/// for components within an ulp of zero and the remainder of the reduction.
pub(crate) const SIN_COS_NEAR_TINY: f64 = 1e-30;

/// `sin a` and `cos a` for phases `|a| <= 7` (a reduced phase, or one turn of one),
/// within [`SIN_COS_NEAR_REL`] of `a.sin_cos()`, without a branch so that a loop over
/// it runs two lanes to a register; NaN for phases beyond 7, infinities and NaN.
/// With `REDUCE`, the input is any phase `x`, taken first to
/// `x - 2 pi round(x / 2 pi)` exactly as `sim::phase_history::cis` does (NaN where
/// `|x / 2 pi| >= 2^52`, where `round` is not inline).
///
/// A quadrant `j` (-4..=4; `a 2 / pi` rounded by adding and taking away 1.5 2^52, whose
/// low bits are then `j mod 4`); `pi / 2` in three parts of which the first two have
/// 31 and 32 bits (`j P1` and `j P2` are exact, `a - j P1` is exact by Sterbenz's lemma, and so
/// is the next step when `r` is small); the Taylor polynomials of `sin` and `cos` on
/// `|r| <= pi / 4`; the quadrant's swap and signs by bit masks. Not the library's
/// bits: callers keep only what rounds to the library's `f32` ([`f32_within`]) and
/// ask the library otherwise.
#[inline(always)]
pub(crate) fn sin_cos_near<const REDUCE: bool>(x: f64) -> (f64, f64) {
    const TAU: f64 = std::f64::consts::TAU;
    const P1: f64 = 1.570_796_326_734_125_6;
    const P2: f64 = 6.077_100_506_303_966e-11;
    const P3: f64 = 2.022_266_248_795_950_6e-21;
    let (a, in_range) = if REDUCE {
        // `round`'s inline path, without its branch.
        let y = x / TAU;
        let ya = y.abs();
        (x - TAU * round_abs(ya).copysign(y), ya < TWO_52)
    } else {
        (x, x.abs() <= 7.0)
    };
    let t = a * std::f64::consts::FRAC_2_PI + ROUNDER;
    let j = t - ROUNDER;
    let q = t.to_bits();
    let r = ((a - j * P1) - j * P2) - j * P3;
    let (sb, cb) = taylor_sin_cos(r);
    let (sb, cb) = (sb.to_bits(), cb.to_bits());
    // j = 0, 1, 2, 3 (mod 4): (s, c), (c, -s), (-s, -c), (-c, s).
    let swap = (q & 1).wrapping_neg();
    let sin = ((sb & !swap) | (cb & swap)) ^ ((q & 2) << 62);
    let cos = ((cb & !swap) | (sb & swap)) ^ ((q.wrapping_add(1) & 2) << 62);
    let ok = in_range & (a.abs() <= 7.0);
    (
        if ok { f64::from_bits(sin) } else { f64::NAN },
        if ok { f64::from_bits(cos) } else { f64::NAN },
    )
}

/// `(sin r, cos r)` by their Taylor polynomials to `r^15` and `r^16`, for `|r| <= pi / 4`
/// (the tails beyond are below 5e-17 there; the Horner sums add about two ulps, and
/// `sin r` keeps its relative precision near 0). [`sin_cos_near`] and [`sin_cos_pi`]
/// share them. Without a branch.
#[inline(always)]
fn taylor_sin_cos(r: f64) -> (f64, f64) {
    let z = r * r;
    // 1/3!, 1/5!, ..., 1/15! and 1/4!, ..., 1/16!, alternating in sign.
    let sp = -1.666_666_666_666_666_6e-1
        + z * (8.333_333_333_333_333e-3
            + z * (-1.984_126_984_126_984e-4
                + z * (2.755_731_922_398_589_3e-6
                    + z * (-2.505_210_838_544_172e-8
                        + z * (1.605_904_383_682_161_3e-10 + z * -7.647_163_731_819_816e-13)))));
    let cp = 4.166_666_666_666_666_4e-2
        + z * (-1.388_888_888_888_889e-3
            + z * (2.480_158_730_158_73e-5
                + z * (-2.755_731_922_398_589e-7
                    + z * (2.087_675_698_786_81e-9
                        + z * (-1.147_074_559_772_972_5e-11 + z * 4.779_477_332_387_385e-14)))));
    (r + r * z * sp, 1.0 - (0.5 * z - z * z * cp))
}

/// The bound on `|sin_cos_pi(g) - (sin, cos)(pi g)|` (the true values), per component
/// `v`, is `SIN_COS_PI_REL |v| + SIN_COS_PI_TINY` for `|g| <= 1`: the folds onto
/// `[0, 1/4]` are exact (Sterbenz), `pi c` is within half an ulp and the `f64` `pi`
/// within 4e-17 relative of the true product, and [`taylor_sin_cos`] adds two ulps. The
/// bound is about twice their sum; `sin_cos_pi_is_within_its_bound` checks it against
/// the library's `sin_cos` (which is within an ulp of the true values at the rounded
/// phase `pi g`: the test's allowance adds the rounding of that phase).
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) const SIN_COS_PI_REL: f64 = 1e-15;

/// The absolute part of [`SIN_COS_PI_REL`]'s bound: results within an ulp of zero.
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) const SIN_COS_PI_TINY: f64 = 1e-300;

/// `(sin(pi g), cos(pi g))` for `|g| <= 1`, within [`SIN_COS_PI_REL`] of the true
/// values, the same bits on every CPU and instruction set (IEEE operations only, no
/// library call) and without a branch, so a loop over it runs two or four lanes to a
/// register. `g` is folded exactly: `|g|` in `(1/2, 1]` to `1 - |g|` (the cosine
/// changes sign), then `(1/4, 1/2]` to `1/2 - |g|` (sine and cosine swap), so the
/// polynomials see `|pi c| <= pi / 4`, and `sin(pi g)` keeps its relative precision
/// near every multiple of `pi`, where `(pi * g).sin()` loses it to the rounding of
/// `pi` and of the product. Exactly `(+-0, 1)` at `g = +-0`, `(+-1, 0)` at `+-1/2`
/// and `(+-0, -1)` at `+-1`; `sin` is odd and `cos` even in `g`, bit for bit. Beyond
/// `|g| = 1` (and for NaN) the result is meaningless.
#[inline(always)]
pub(crate) fn sin_cos_pi(g: f64) -> (f64, f64) {
    let a = g.abs();
    let far = a > 0.5;
    let b = if far { 1.0 - a } else { a };
    let swap = b > 0.25;
    let c = if swap { 0.5 - b } else { b };
    let (s, co) = taylor_sin_cos(std::f64::consts::PI * c);
    let (s, co) = if swap { (co, s) } else { (s, co) };
    (s.copysign(g), if far { -co } else { co })
}

/// The bound on `|ln_near(u) - u.ln()|` is `LN_NEAR_REL |u.ln()|`, for every `u` in
/// `[2^-1000, 1]`: the split `u = 2^k m` is exact; `s = (m - 1) / (m + 1)` is within
/// an ulp and a half (`m - 1` is exact); the series tail beyond `s^19` is below
/// 3e-17 of the result; the sum `k ln 2 + ln m` adds an ulp or two (`|ln m| <= 0.35`
/// while `|k ln 2| >= 0.69` for `k != 0`, so it does not cancel); the library's `ln`
/// is within one ulp. The bound is about twice their sum; `ln_near_is_within_its_bound_of_the_library`
/// checks that the measured gap is below a third of it.
pub(crate) const LN_NEAR_REL: f64 = 1e-15;

/// `ln u` for `u` in `[2^-1000, 1]` (NaN outside), within [`LN_NEAR_REL`] of `u.ln()`,
/// without a branch so that a loop over it runs two lanes to a register: `u = 2^k m`
/// with `m` in `[sqrt(1/2), sqrt(2))` by integer operations on the bits, then
/// `ln m = 2 atanh(s)`, `s = (m - 1) / (m + 1)`, by its odd series to `s^19`
/// (`|s| <= 0.172`), and `k ln 2` in two parts of which the first has 46 bits (so
/// `k ln2_hi` is exact for `|k| < 128`, the speckle draws' `k >= -32`; below, one more
/// rounding of half an ulp, where the sum does not cancel). Not the library's bits:
/// see [`sin_cos_near`].
#[inline(always)]
pub(crate) fn ln_near(u: f64) -> f64 {
    const SQRT_HALF_BITS: u64 = 0x3fe6_a09e_667f_3bcd;
    const LN2_HI: f64 = 0.693_147_180_559_933;
    const LN2_LO: f64 = 1.234_666_604_147_77e-14;
    let b = u.to_bits();
    // k = floor(log2(u / sqrt(1/2))), from the exponent field after the offset.
    let k = (b.wrapping_sub(SQRT_HALF_BITS) as i64) >> 52;
    let m = f64::from_bits(b.wrapping_sub((k as u64) << 52));
    let kf = f64_of_int(k);
    let s = (m - 1.0) / (m + 1.0);
    let z = s * s;
    let p = 6.666_666_666_666_666e-1
        + z * (4e-1
            + z * (2.857_142_857_142_857e-1
                + z * (2.222_222_222_222_222e-1
                    + z * (1.818_181_818_181_818_2e-1
                        + z * (1.538_461_538_461_538_5e-1
                            + z * (1.333_333_333_333_333_3e-1
                                + z * (1.176_470_588_235_294_1e-1 + z * 1.052_631_578_947_368_4e-1)))))));
    let ln_m = 2.0 * s + s * z * p;
    let v = kf * LN2_HI + (kf * LN2_LO + ln_m);
    let ok = (u >= f64::from_bits(0x0170_0000_0000_0000)) & (u <= 1.0);
    if ok { v } else { f64::NAN }
}

/// `v as f32`, and whether every `f64` within `tol` of `v` rounds to that same
/// nonzero `f32` (then any value known to lie within `tol` of `v` rounds to it too),
/// without a branch. Not vouched for: NaN, `tol <= 0`, an `f32` rounding boundary
/// (a midpoint between `f32`s, overflow) within `tol` of `v`, and zero (whose sign
/// a value within `tol` need not share). `tol` should cover the rounding of
/// `v +- tol`, half an ulp of `v`.
#[inline(always)]
pub(crate) fn f32_within(v: f64, tol: f64) -> (f32, bool) {
    let f = v as f32;
    let fd = f64::from(f);
    let ok = (tol > 0.0) & (fd != 0.0) & (f64::from((v - tol) as f32) == fd) & (f64::from((v + tol) as f32) == fd);
    (f, ok)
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
        for y in specials.into_iter().chain(spread_values(200_000)) {
            assert_eq!(round_select(y).to_bits(), round(y).to_bits(), "round_select({y:e})");
        }
    }

    /// `sin_cos_near` keeps well inside its bound of the library's `sin_cos` on
    /// random phases over the accepted range, quadrant edges and their neighbours
    /// (multiples of `pi / 4`), tiny and zero phases, and (reducing) on phases of every
    /// magnitude against the reduction `cis` makes; it gives NaN for NaN, infinities,
    /// phases beyond 7 and (reducing) beyond 2^52 turns.
    #[test]
    fn sin_cos_near_is_within_its_bound_of_the_library() {
        let mut worst = 0.0f64;
        let mut gap = |(s, c): (f64, f64), (ls, lc): (f64, f64), a: f64| {
            for (v, lv) in [(s, ls), (c, lc)] {
                assert!(!v.is_nan(), "sin_cos_near({a:e}) declined");
                worst = worst.max((v - lv).abs() / (SIN_COS_NEAR_REL * lv.abs() + SIN_COS_NEAR_TINY));
            }
        };
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        for _ in 0..2_000_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let a = ((x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * 7.0;
            gap(sin_cos_near::<false>(a), a.sin_cos(), a);
        }
        for k in -8i32..=8 {
            let q = f64::from(k) * std::f64::consts::FRAC_PI_4;
            let (mut lo, mut hi) = (q, q);
            for _ in 0..2000 {
                (lo, hi) = (lo.next_down(), hi.next_up());
                gap(sin_cos_near::<false>(lo), lo.sin_cos(), lo);
                gap(sin_cos_near::<false>(hi), hi.sin_cos(), hi);
            }
        }
        for a in [
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            1e-9,
            7.0,
            -7.0,
            std::f64::consts::TAU,
            6.283_185_307_179_585,
        ] {
            gap(sin_cos_near::<false>(a), a.sin_cos(), a);
        }
        let tau = std::f64::consts::TAU;
        for y in spread_values(500_000).chain([0.5 * tau, -0.5 * tau, 2.5 * tau, 1e15 * tau]) {
            gap(sin_cos_near::<true>(y), (y - tau * round(y / tau)).sin_cos(), y);
        }
        assert!(worst <= 1.0 / 3.0, "worst gap {worst} of the bound");
        for a in [
            7.000_000_000_000_001,
            -7.5,
            1e3,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ] {
            let (s, c) = sin_cos_near::<false>(a);
            assert!(s.is_nan() && c.is_nan(), "sin_cos_near({a:e})");
        }
        for y in [2.9e16, -1e300, f64::INFINITY, f64::NAN] {
            let (s, c) = sin_cos_near::<true>(y);
            assert!(s.is_nan() && c.is_nan(), "sin_cos_near::<true>({y:e})");
        }
    }

    /// `sin_cos_pi` keeps within its bound of the true values: against the library's
    /// `sin_cos` of the rounded phase `pi g` (allowed the error that rounding makes,
    /// `|cos| ulp(pi g)` in the sine and `|sin| ulp(pi g)` in the cosine, and the
    /// library's ulp) on random `g` of `[-1, 1]`, the fold points `1/4`, `1/2`, `3/4`
    /// and their neighbours, and tiny `g`; exact at `0`, `1/2`, `1` and their negatives;
    /// odd and even bit for bit; `sin^2 + cos^2` within four ulps of 1; and on the
    /// values the IG point-spread rows use (`k / 51`).
    #[test]
    fn sin_cos_pi_is_within_its_bound() {
        let pi = std::f64::consts::PI;
        let mut worst = 0.0f64;
        let mut check = |g: f64| {
            let (s, c) = sin_cos_pi(g);
            let x = pi * g;
            let (ls, lc) = x.sin_cos();
            // The library's own ulp, and what rounding `pi g` moves its result by (half
            // an ulp of `x`, plus the `f64` `pi`'s own 3.9e-17 relative).
            let moved = 0.5 * (x.abs().next_up() - x.abs()) + 4e-17 * x.abs();
            for (v, lv, slope) in [(s, ls, lc.abs()), (c, lc, ls.abs())] {
                let allowed = SIN_COS_PI_REL * lv.abs() + SIN_COS_PI_TINY + 1.2e-16 * lv.abs() + slope * moved;
                worst = worst.max((v - lv).abs() / allowed);
            }
            assert!(
                (s * s + c * c - 1.0).abs() <= 4.0 * f64::EPSILON,
                "sin_cos_pi({g:e}): s^2 + c^2 = {}",
                s * s + c * c
            );
            let (ns, nc) = sin_cos_pi(-g);
            assert_eq!(
                (ns.to_bits(), nc.to_bits()),
                ((-s).to_bits(), c.to_bits()),
                "sin_cos_pi(-{g:e})"
            );
        };
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        for _ in 0..1_000_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            check((x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0);
        }
        for q in [0.25f64, 0.5, 0.75, 1.0] {
            let (mut lo, mut hi) = (q, q);
            for _ in 0..2000 {
                (lo, hi) = (lo.next_down(), hi.next_up());
                check(lo);
                if hi <= 1.0 {
                    check(hi);
                }
            }
        }
        for g in [1e-300, 1e-20, 1e-9, 1.0 / 3.0, 1.0 / 6.0] {
            check(g);
        }
        for n in [1usize, 2, 3, 15, 51, 64, 101] {
            for k in 0..n {
                check(k as f64 / n as f64);
            }
        }
        // The reference's phase error is allowed at its full size (not doubled, as
        // `SIN_COS_PI_REL` is): the worst seen is about 0.55 of the allowance, near
        // `g = +-1/2, +-1`, where the library's result is the one that moved.
        assert!(worst <= 1.0, "worst gap {worst} of the bound");
        let exact = [(0.0, 0.0, 1.0), (0.5, 1.0, 0.0), (1.0, 0.0, -1.0)];
        for (g, s, c) in exact {
            for sign in [1.0, -1.0] {
                let (gs, gc) = sin_cos_pi(sign * g);
                assert_eq!(
                    (gs.to_bits(), gc.to_bits()),
                    ((sign * s).to_bits(), f64::to_bits(c)),
                    "sin_cos_pi({})",
                    sign * g
                );
            }
        }
        // Where `(pi g).sin()` and `.cos()` lose their relative precision, near each
        // component's zeros, `sin_cos_pi` keeps it: against libm at the small angle
        // `pi d` (whose rounding is relative) for `g = 1 - d`, `1/2 -+ d` and `-1 + d`
        // (all exact for `d = 2^-j`, `j <= 52`).
        for j in 3..=52 {
            let d = 2f64.powi(-j);
            let want = (pi * d).sin();
            let near = |v: f64, w: f64, what: &str| {
                assert!(
                    (v - w).abs() <= 4.0 * f64::EPSILON * w.abs(),
                    "{what}, d = 2^-{j}: {v:e}, want {w:e}"
                );
            };
            near(sin_cos_pi(1.0 - d).0, want, "sin(pi (1 - d))");
            near(sin_cos_pi(-1.0 + d).0, -want, "sin(pi (-1 + d))");
            near(sin_cos_pi(0.5 - d).1, want, "cos(pi (1/2 - d))");
            near(sin_cos_pi(0.5 + d).1, -want, "cos(pi (1/2 + d))");
            near(sin_cos_pi(-0.5 + d).1, want, "cos(pi (-1/2 + d))");
        }
    }

    /// `ln_near` keeps well inside its bound of the library's `ln` on random
    /// values over `(0, 1]` of every magnitude down to 2^-1000, the split points
    /// `2^k sqrt(1/2)` and their neighbours, powers of two and 1; NaN outside.
    #[test]
    fn ln_near_is_within_its_bound_of_the_library() {
        let mut worst = 0.0f64;
        let mut check = |u: f64| {
            let (v, lv) = (ln_near(u), u.ln());
            assert!(!v.is_nan(), "ln_near({u:e}) declined");
            if lv != 0.0 {
                worst = worst.max((v - lv).abs() / (LN_NEAR_REL * lv.abs()));
            } else {
                assert_eq!(v, 0.0, "ln_near(1)");
            }
        };
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        for i in 0..2_000_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let u = ((x >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
            // Every fifth in (2^-33, 1], as the speckle draws make them; the rest anywhere down to 2^-1000.
            let u = if i % 5 == 0 {
                (((x >> 32) as f64) + 1.0) / 4_294_967_296.0
            } else {
                u.powf(1.0 + (i % 997) as f64)
            };
            if u >= 2f64.powi(-1000) {
                check(u);
            }
        }
        for k in -999i32..=0 {
            let q = std::f64::consts::FRAC_1_SQRT_2 * 2f64.powi(k);
            let (mut lo, mut hi) = (q, q);
            for _ in 0..20 {
                (lo, hi) = (lo.next_down(), hi.next_up());
                if hi <= 1.0 {
                    check(hi);
                }
                check(lo);
            }
            check(2f64.powi(k));
        }
        assert!(worst <= 1.0 / 3.0, "worst gap {worst} of the bound");
        for u in [
            0.0,
            -0.5,
            1.000_000_000_000_000_2,
            2.0,
            2f64.powi(-1001),
            f64::INFINITY,
            f64::NAN,
        ] {
            assert!(ln_near(u).is_nan(), "ln_near({u:e})");
        }
    }

    /// `f32_within` vouches for the `f32` only when no rounding boundary (a midpoint
    /// between `f32`s, the sign of zero, overflow) lies within `tol`.
    #[test]
    fn f32_within_declines_every_rounding_boundary() {
        let vouched = |v: f64, tol: f64| {
            let (f, ok) = f32_within(v, tol);
            assert_eq!(f.to_bits(), (v as f32).to_bits());
            ok.then_some(f)
        };
        for f in [1.0f32, 0.75, -3.25e-3, 1.5e-30, -2.0, f32::MAX.next_down()] {
            let v = f64::from(f);
            let mid_up = (v + f64::from(f.next_up())) / 2.0;
            let mid_down = (v + f64::from(f.next_down())) / 2.0;
            let gap = mid_up - v;
            assert_eq!(vouched(v, gap / 2.0), Some(f), "{f:e}");
            assert_eq!(vouched(v + gap / 2.0, gap / 4.0), Some(f), "{f:e}");
            // The boundary itself, and values within `tol` of it on either side.
            for w in [mid_up, mid_down, mid_up.next_down(), mid_down.next_up()] {
                assert_eq!(vouched(w, gap / 1e6), None, "{w:e} near a midpoint of {f:e}");
            }
            assert_eq!(vouched(v, 0.0), None);
            assert_eq!(vouched(v, -1.0), None);
        }
        // Either sign of zero within reach, zero itself, overflow within reach, NaN.
        assert_eq!(vouched(1e-50, 1e-60), None);
        assert_eq!(vouched(0.0, 1e-300), None);
        assert_eq!(vouched(-0.0, 1e-300), None);
        assert_eq!(vouched(f64::from(f32::MAX), 2e31), None);
        assert_eq!(vouched(f64::NAN, 1e-9), None);
    }
}
