//! The widest vector instructions the CPU has, chosen at run time.
//!
//! The hot loops of the z-buffer ([`crate::raster`]), the IG point-spread sums
//! ([`crate::ig`]), the SAL phase-history kernels and the speckle draws are written so
//! that the compiler vectorises them. The baseline x86-64 build has SSE2 only (two
//! `f64` or four `f32` lanes to a register); the crate-private `wide` runs such a loop
//! compiled for x86-64-v3 (AVX2: four `f64` or eight `f32` lanes) when the CPU has it,
//! through `pulp`'s dispatch. The `unsafe` call of a `#[target_feature]` function lives
//! in that crate, behind its feature check, so this workspace keeps `unsafe_code =
//! "forbid"`. Code reached from the closure gets the wide instructions only where it is
//! inlined into it (`#[inline(always)]` closures and callees).
//!
//! Only the instructions differ, never the arithmetic: each lane sees the same IEEE
//! operations in the same order (Rust never fuses a multiply and an add by itself, and
//! no kernel asks for `mul_add`, but for the ray caster's lane copy of glam's cross
//! product, which fuses exactly where glam does: when the whole build has FMA; glam's
//! own choice of instructions is fixed when glam is compiled), so both paths give the
//! same bits. `wide_paths_give_the_same_bits` checks
//! that on whole IG and SAL images; `SALATR_SIMD=baseline` in the environment (or
//! [`set_enabled`]) runs the baseline path, for comparison. Other architectures always
//! run as compiled.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

/// The dispatcher, detected once; the baseline when the environment sets
/// `SALATR_SIMD=baseline` (any case). Any other value is reported once on stderr and
/// ignored.
static ARCH: OnceLock<pulp::Arch> = OnceLock::new();

/// Cleared by [`set_enabled`]`(false)`: every kernel then runs the baseline build.
static ENABLED: AtomicBool = AtomicBool::new(true);

fn detect() -> pulp::Arch {
    match std::env::var("SALATR_SIMD") {
        Ok(v) if v.eq_ignore_ascii_case("baseline") => return pulp::Arch::Scalar,
        Ok(v) if !v.is_empty() => {
            eprintln!("warning: SALATR_SIMD={v}: the one value read is \"baseline\"; using the widest instruction set")
        }
        _ => {}
    }
    pulp::Arch::new()
}

/// Whether the environment asks for the baseline (`SALATR_SIMD=baseline`).
#[cfg(test)]
fn baseline_asked() -> bool {
    std::env::var("SALATR_SIMD").is_ok_and(|v| v.eq_ignore_ascii_case("baseline"))
}

/// The wide dispatcher, or `None` for the baseline path.
#[inline(always)]
fn arch() -> Option<pulp::Arch> {
    if !ENABLED.load(Ordering::Relaxed) {
        return None;
    }
    match *ARCH.get_or_init(detect) {
        #[cfg(target_arch = "x86_64")]
        a @ pulp::Arch::V3(_) => Some(a),
        _ => None,
    }
}

/// Runs `f` compiled for the widest instruction set available (see the module docs);
/// pass an `#[inline(always)]` closure.
#[inline(always)]
pub(crate) fn wide<R>(f: impl FnOnce() -> R) -> R {
    match arch() {
        Some(a) => a.dispatch(f),
        None => f(),
    }
}

/// Whether [`wide`] takes the wide path now: for a kernel whose best lane count
/// differs between the two (which changes nothing but speed).
#[inline(always)]
pub(crate) fn is_wide() -> bool {
    arch().is_some()
}

/// How many items ahead a loop over hits asks for what a later item reads from memory
/// ([`prefetch`]): a few items' work hides most of a load from memory.
pub(crate) const PREFETCH_AHEAD: usize = 12;

/// Hints the first and last cache lines of `x` (all of it, for the small values this
/// is used on) into every cache level, so that a load of `x` a little later does not
/// wait for memory. Only a hint: it changes no result, and does
/// nothing where the CPU has no SSE (every x86-64 CPU has it) or on other
/// architectures. `pulp`'s SSE token makes the intrinsic a safe call.
#[inline(always)]
pub(crate) fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    if let Some(sse) = pulp::core_arch::x86::Sse::try_new() {
        use std::arch::x86_64::_MM_HINT_T0;
        let p: *const i8 = std::ptr::from_ref(x).cast();
        sse._mm_prefetch::<_MM_HINT_T0>(p);
        // The last byte's line too, where `x` may straddle two (a value no larger than
        // its alignment lies within one line).
        if std::mem::size_of::<T>() > std::mem::align_of::<T>() {
            sse._mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(std::mem::size_of::<T>() - 1));
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Whether the kernels may use instructions beyond the baseline (they do by default,
/// unless `SALATR_SIMD=baseline`); `false` runs every kernel as the baseline build,
/// for comparing the two in one process. The results are the same either way.
pub fn set_enabled(on: bool) {
    ENABLED.store(on, Ordering::Relaxed);
}

/// Seconds of `runs` calls of `f` on the default path and of `runs` on the baseline
/// `(default, baseline)`, the two in turn and which goes first alternating from run to
/// run: for benches, so that a speed-up is quoted against a baseline timed in the same
/// process on the same (perhaps busy) machine. Leaves [`set_enabled`] as it found it.
pub fn time_both_paths(runs: usize, mut f: impl FnMut()) -> (Vec<f64>, Vec<f64>) {
    let was = ENABLED.load(Ordering::Relaxed);
    let (mut wide, mut base) = (Vec::with_capacity(runs), Vec::with_capacity(runs));
    for r in 0..runs {
        for on in if r % 2 == 0 { [true, false] } else { [false, true] } {
            set_enabled(on);
            let t = std::time::Instant::now();
            f();
            let s = t.elapsed().as_secs_f64();
            if on { wide.push(s) } else { base.push(s) }
        }
    }
    set_enabled(was);
    (wide, base)
}

/// The instruction set the kernels use now: `"x86-64-v3"` (AVX2) or `"baseline"`.
pub fn instruction_set() -> &'static str {
    if is_wide() { "x86-64-v3" } else { "baseline" }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Look;
    use crate::ig::{IgParams, ig_image};
    use crate::sim::{SalParams, Simulator};
    use crate::targets::builtin;

    /// Every kernel behind [`wide`] on both paths, on whole images: IG images, the SAL
    /// scatterer grid's hits, SAL images at SA 1 and SA 4 (speckle, phase history,
    /// polar format). Other tests may run meanwhile on either path; their results do
    /// not depend on it, which is what this checks. On an x86-64 CPU with AVX2 (and
    /// no `SALATR_SIMD=baseline`) the first path must be the wide one; elsewhere the
    /// test compares the baseline with itself and says so. It is the one test that
    /// switches paths, so its paired-timing check sees only its own switches.
    #[test]
    fn wide_paths_give_the_same_bits() {
        /// Turns the wide path back on however the test ends.
        struct Restore;
        impl Drop for Restore {
            fn drop(&mut self) {
                set_enabled(true);
            }
        }
        let _restore = Restore;
        let mesh = builtin("tacoma").expect("built-in");
        let sim = Simulator::new(&mesh);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        let run = |on: bool| {
            set_enabled(on);
            let name = instruction_set();
            let mut out = Vec::new();
            for k in 0..6 {
                let look = Look::new(37.0 + 61.0 * k as f64, 12.0 + 4.0 * k as f64);
                out.push(bits(
                    &ig_image(sim.scene(), &mesh, look, &IgParams::default())
                        .expect("ig")
                        .data,
                ));
                let hits = sim.scene().cast_grid(look, &SalParams::sal().grid_spec()).hits;
                out.push(
                    hits.iter()
                        .flat_map(|h| {
                            let [p, n] = [h.point, h.normal].map(|v| v.to_array().map(f64::to_bits));
                            p.into_iter().chain(n).chain([u64::from(h.tri), h.cos_gamma.to_bits()])
                        })
                        .collect(),
                );
                for sa in [1, 4] {
                    let p = SalParams {
                        sa,
                        seed: 11 + k,
                        ..SalParams::sal()
                    };
                    out.push(bits(&sim.image(look, &p).expect("sal").data));
                }
            }
            (name, out)
        };
        let ((wide_name, a), (base_name, b)) = (run(true), run(false));
        assert_eq!(base_name, "baseline");
        #[cfg(target_arch = "x86_64")]
        if pulp::x86::V3::try_new().is_some() && !baseline_asked() {
            assert_eq!(
                wide_name, "x86-64-v3",
                "this CPU has AVX2 but the kernels did not use it"
            );
        }
        if wide_name == "baseline" {
            eprintln!("wide_paths_give_the_same_bits: no wide path here; the baseline compared with itself");
        }
        assert_eq!(a.len(), b.len());
        for (k, (x, y)) in a.iter().zip(&b).enumerate() {
            assert!(!x.is_empty(), "output {k} is empty");
            assert!(x == y, "output {k} differs between {wide_name} and the baseline");
        }
        // The benches' paired timing (here, where nothing else switches paths): runs in
        // turn, the first path alternating, and the switch left as it was.
        set_enabled(true);
        let mut seen = Vec::new();
        let (w, b) = time_both_paths(3, || seen.push(instruction_set()));
        assert_eq!((w.len(), b.len()), (3, 3));
        let (x, y) = (wide_name, "baseline");
        assert_eq!(seen, [x, y, y, x, x, y]);
        assert_eq!(instruction_set(), wide_name);
    }
}
