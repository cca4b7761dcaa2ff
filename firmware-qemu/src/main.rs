//! atr-core on a Cortex-M4F (QEMU `mps2-an386`): the no_std probe's data, classified
//! on the target.
//!
//! The image embeds `probe/data/probe.atrpack` (in flash, `.rodata`) and
//! `probe/data/probe_image.u16le`, runs the probe's four classifications (QMSE and
//! MPM, shift radius 0 and 2, pose 127.5 deg) and the probe's two classifications at
//! the core's own pose estimate (`classify_auto`, QMSE and MPM), and writes the decisions to the
//! host's stdout over semihosting in the probe's format, so `.ci/run` can diff
//! them with `probe/data/expected.txt` (written by atr-model's `probe_data` test on
//! the host). Then it replays one golden case (`tests/golden/nq8_15x15`: nQ = 8,
//! 2-byte MPM indices, wrapped poses, zero and saturated images): it reads the
//! queries from the left of each `=>` of the case's `expected.txt` and prints
//! whole lines, which `.ci/run` diffs with that file's non-comment lines. It exits
//! through semihosting: 0 when every classification ran, 1 otherwise.
//!
//! Then the 5-class case (`firmware-qemu/data/`, written by atr-model's
//! `firmware_data` test): two images, each classified by QMSE and MPM at a given
//! pose and at the core's own pose estimate, each decision accepted or "unknown"
//! by the pack's rejection thresholds (`Decision::accepted`); `.ci/run` diffs those lines with
//! `data/reject5_expected.txt`. For these it also measures the stack: before each
//! call the 64 KiB below the stack pointer are painted with a pattern, after it
//! the lowest overwritten word gives the high-water mark (scratch and image live
//! in statics, so the figure is the core's own frames).
//!
//! On stderr it prints, per classification, the SysTick ticks it took and the
//! instructions they stand for: run under `-icount shift=0` (the runner in
//! `.cargo/config.toml`), QEMU advances its virtual clock one nanosecond per
//! instruction, and the board's 25 MHz SysTick then ticks once per 40
//! instructions. Without `-icount` the figure is host wall time and means nothing.

#![no_std]
#![no_main]

use atr_core::{Algorithm, AutoOptions, Options, Pack, Pose, Scratch, classify, classify_auto};
use core::fmt::Write;
use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hio};

/// The probe's template pack (in flash: a `static` of borrowed bytes).
static PACK: &[u8] = include_bytes!("../../probe/data/probe.atrpack");
/// The probe's test image, `u16` little-endian, 51 x 51.
static IMAGE: &[u8] = include_bytes!("../../probe/data/probe_image.u16le");
const PIXELS: usize = 51 * 51;
/// The golden case `nq8_15x15` (see `tests/tests/golden_core.rs`).
static GOLDEN_PACK: &[u8] = include_bytes!("../../tests/golden/nq8_15x15.atrpack");
static GOLDEN_IMAGES: &[u8] = include_bytes!("../../tests/golden/nq8_15x15.images.u16le");
static GOLDEN_EXPECTED: &[u8] = include_bytes!("../../tests/golden/nq8_15x15.expected.txt");
const GOLDEN_PIXELS: usize = 15 * 15;
/// The 5-class case: pack (with rejection thresholds), images and the test poses
/// (millidegrees).
static R5_PACK: &[u8] = include_bytes!("../data/reject5.atrpack");
static R5_IMAGES: &[u8] = include_bytes!("../data/reject5_images.u16le");
const R5_POSES_MDEG: [i64; 2] = [127_500, 127_500];
/// Stack painting: pattern, depth painted below the stack pointer, and the top
/// bytes left unpainted (the painting function's own frame).
const PAINT: u32 = 0x5AA5_C33C;
const PAINT_DEPTH: usize = 64 * 1024;
const PAINT_GUARD: usize = 256;
/// Estimated pose of the embedded image, millidegrees.
const POSE_MDEG: i64 = 127_500;
/// mps2-an386 system clock, which clocks SysTick with `CLKSOURCE = 1`.
const SYSCLK_HZ: u64 = 25_000_000;
/// Instructions per SysTick tick under `-icount shift=0` (1 ns each).
const INSNS_PER_TICK: u64 = 1_000_000_000 / SYSCLK_HZ;

/// A fixed-capacity text buffer (no allocator).
struct Buf {
    bytes: [u8; 8192],
    len: usize,
}

impl Buf {
    const fn new() -> Self {
        Self {
            bytes: [0; 8192],
            len: 0,
        }
    }
    fn as_bytes(&self) -> &[u8] {
        self.bytes.get(..self.len).unwrap_or(&[])
    }
}

impl Write for Buf {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let end = self.len.checked_add(s.len()).ok_or(core::fmt::Error)?;
        let dst = self.bytes.get_mut(self.len..end).ok_or(core::fmt::Error)?;
        dst.copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

/// A free-running 24-bit down-counter on the core clock.
fn start_systick(syst: &mut SYST) {
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_counter();
}

/// Ticks elapsed from `start` to `end` of the down-counter (one wrap at most).
fn ticks(start: u32, end: u32) -> u64 {
    u64::from(start.wrapping_sub(end) & 0x00FF_FFFF)
}

/// Runs the four classifications, decisions to `out`, timings to `timing`.
fn run(out: &mut Buf, timing: &mut Buf) -> Result<(), ()> {
    let pack = match Pack::from_bytes(PACK) {
        Ok(p) => p,
        Err(e) => {
            let _ = writeln!(out, "pack error: {e}");
            return Err(());
        }
    };
    let mut image = [0u16; PIXELS];
    for (px, b) in image.iter_mut().zip(IMAGE.chunks_exact(2)) {
        *px = u16::from_le_bytes([b[0], b[1]]);
    }
    let mut scratch = Scratch::<PIXELS>::new();
    for (algorithm, max_shift) in [
        (Algorithm::Qmse, 0u8),
        (Algorithm::Mpm, 0),
        (Algorithm::Qmse, 2),
        (Algorithm::Mpm, 2),
    ] {
        let opts = Options { algorithm, max_shift };
        let t0 = SYST::get_current();
        let result = classify(&pack, &image, Pose::from_millidegrees(POSE_MDEG), &opts, &mut scratch);
        let dt = ticks(t0, SYST::get_current());
        match result {
            Ok(d) => {
                let _ = write!(
                    out,
                    "{algorithm} s={max_shift}: class={} bin={} scores=",
                    d.class, d.bin
                );
                for s in d.scores() {
                    let _ = write!(out, " {}@{},{}", s.score, s.shift.dr, s.shift.dc);
                }
                let _ = writeln!(out);
                let _ = writeln!(
                    timing,
                    "{algorithm} s={max_shift}: {dt} SysTick ticks = ~{} instructions (under -icount shift=0)",
                    dt * INSNS_PER_TICK
                );
            }
            Err(e) => {
                let _ = writeln!(out, "classify error: {e}");
                return Err(());
            }
        }
    }
    // The core's own pose estimate (default refinement), shift radius 0.
    for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
        let opts = Options {
            algorithm,
            max_shift: 0,
        };
        let t0 = SYST::get_current();
        let result = classify_auto(&pack, &image, &opts, &AutoOptions::DEFAULT, &mut scratch);
        let dt = ticks(t0, SYST::get_current());
        match result {
            Ok(a) => {
                let axis = a.axis.map_or(u32::MAX, |x| x.mdeg);
                let _ = write!(
                    out,
                    "auto {algorithm} s=0: pose_mdeg={} axis_mdeg={axis} class={} bin={} scores=",
                    a.pose.millidegrees(),
                    a.decision.class,
                    a.decision.bin
                );
                for s in a.decision.scores() {
                    let _ = write!(out, " {}@{},{}", s.score, s.shift.dr, s.shift.dc);
                }
                let _ = writeln!(out);
                let _ = writeln!(
                    timing,
                    "auto {algorithm} s=0 ({} classifications): {dt} SysTick ticks = ~{} instructions (under -icount shift=0)",
                    AutoOptions::DEFAULT.classifications(),
                    dt * INSNS_PER_TICK
                );
            }
            Err(e) => {
                let _ = writeln!(out, "classify error: {e}");
                return Err(());
            }
        }
    }
    Ok(())
}

/// Paints `[sp - PAINT_DEPTH, sp - PAINT_GUARD)` with [`PAINT`].
#[inline(never)]
fn paint_below(sp: usize) {
    let mut a = sp - PAINT_DEPTH;
    while a < sp - PAINT_GUARD {
        // SAFETY: RAM below the live stack (4 MiB of stack, see memory.x), not in use
        // by any frame: the painting function's own frame is within PAINT_GUARD.
        unsafe { core::ptr::write_volatile(a as *mut u32, PAINT) };
        a += 4;
    }
}

/// Bytes below `sp` that no longer hold the paint (the high-water mark).
#[inline(never)]
fn used_below(sp: usize) -> usize {
    let mut a = sp - PAINT_DEPTH;
    // SAFETY: the same painted RAM, read back.
    while a < sp - PAINT_GUARD && unsafe { core::ptr::read_volatile(a as *const u32) } == PAINT {
        a += 4;
    }
    sp - a
}

/// Runs `f` on a painted stack: its result, stack high-water mark (bytes) and
/// SysTick ticks.
#[inline(always)]
fn measured<R>(f: impl FnOnce() -> R) -> (R, usize, u64) {
    let sp = cortex_m::register::msp::read() as usize;
    paint_below(sp);
    let t0 = SYST::get_current();
    let r = f();
    let dt = ticks(t0, SYST::get_current());
    (r, used_below(sp), dt)
}

/// One 5-class decision line: accepted when the declared class's score is within
/// its threshold.
fn r5_line(out: &mut Buf, head: (usize, &str, Algorithm), pose: Option<u32>, d: &atr_core::Decision, accepted: bool) {
    let _ = write!(out, "reject5 image={} {} {}:", head.0, head.1, head.2);
    if let Some(p) = pose {
        let _ = write!(out, " pose_mdeg={p}");
    }
    let _ = write!(
        out,
        " class={} bin={} accepted={} scores=",
        d.class,
        d.bin,
        u8::from(accepted)
    );
    for s in d.scores() {
        let _ = write!(out, " {}", s.score);
    }
    let _ = writeln!(out);
}

/// The 5-class case: decisions to `out`, instructions and stack to `timing`.
fn run_reject5(out: &mut Buf, timing: &mut Buf) -> Result<(), ()> {
    let pack = Pack::from_bytes(R5_PACK).map_err(|e| {
        let _ = writeln!(out, "reject5 pack error: {e}");
    })?;
    let scratch = cortex_m::singleton!(: Scratch<PIXELS> = Scratch::new()).ok_or(())?;
    let image = cortex_m::singleton!(: [u16; PIXELS] = [0; PIXELS]).ok_or(())?;
    let (nb, nc) = (pack.n_bins(), pack.n_classes());
    let _ = writeln!(
        timing,
        "reject5: {} classes x {} bins, pack {} bytes, scratch {} bytes (static)",
        nc,
        nb,
        R5_PACK.len(),
        Scratch::<PIXELS>::bytes()
    );
    for (i, &pose) in R5_POSES_MDEG.iter().enumerate() {
        let bytes = R5_IMAGES.get(i * 2 * PIXELS..(i + 1) * 2 * PIXELS).ok_or(())?;
        for (px, b) in image.iter_mut().zip(bytes.chunks_exact(2)) {
            *px = u16::from_le_bytes([b[0], b[1]]);
        }
        for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
            let opts = Options {
                algorithm,
                max_shift: 0,
            };
            let accept = |d: &atr_core::Decision| d.accepted();
            let (r, stack, dt) = measured(|| {
                classify(&pack, &image[..], Pose::from_millidegrees(pose), &opts, scratch).map(|d| {
                    let a = accept(&d);
                    (d, a)
                })
            });
            let (d, accepted) = r.map_err(|e| {
                let _ = writeln!(out, "reject5 classify error: {e}");
            })?;
            r5_line(out, (i, "given", algorithm), None, &d, accepted);
            let _ = writeln!(
                timing,
                "reject5 image={i} given {algorithm} + rejection: ~{} instructions, stack {stack} bytes",
                dt * INSNS_PER_TICK
            );
            // The registration search (s = 2): instructions and stack only (its
            // decisions are diffed through the probe's and the golden case's lines).
            let opts2 = Options {
                algorithm,
                max_shift: 2,
            };
            let (r, stack, dt) =
                measured(|| classify(&pack, &image[..], Pose::from_millidegrees(pose), &opts2, scratch).is_ok());
            let _ = writeln!(
                timing,
                "reject5 image={i} given {algorithm} s=2: ~{} instructions, stack {stack} bytes{}",
                dt * INSNS_PER_TICK,
                if r { "" } else { " (error)" }
            );
            let (r, stack, dt) = measured(|| {
                classify_auto(&pack, &image[..], &opts, &AutoOptions::DEFAULT, scratch).map(|a| {
                    let acc = accept(&a.decision);
                    (a, acc)
                })
            });
            let (a, accepted) = r.map_err(|e| {
                let _ = writeln!(out, "reject5 classify error: {e}");
            })?;
            r5_line(
                out,
                (i, "auto", algorithm),
                Some(a.pose.millidegrees()),
                &a.decision,
                accepted,
            );
            let _ = writeln!(
                timing,
                "reject5 image={i} auto {algorithm} ({} classifications) + rejection: ~{} instructions, stack {stack} bytes",
                AutoOptions::DEFAULT.classifications(),
                dt * INSNS_PER_TICK
            );
        }
    }
    Ok(())
}

/// One golden query: image index, pose (millidegrees), options.
fn parse_query(left: &str) -> Option<(usize, i64, Options)> {
    let mut it = left.split_ascii_whitespace();
    let image = it.next()?.strip_prefix("image=")?.parse().ok()?;
    let pose = it.next()?.strip_prefix("pose_mdeg=")?.parse().ok()?;
    let algorithm = match it.next()? {
        "qmse" => Algorithm::Qmse,
        "mpm" => Algorithm::Mpm,
        _ => return None,
    };
    let max_shift = it.next()?.strip_prefix("s=")?.parse().ok()?;
    Some((image, pose, Options { algorithm, max_shift }))
}

/// Replays the golden case's queries, whole lines to `out`.
fn run_golden(out: &mut Buf) -> Result<(), ()> {
    let pack = Pack::from_bytes(GOLDEN_PACK).map_err(|e| {
        let _ = writeln!(out, "golden pack error: {e}");
    })?;
    let text = core::str::from_utf8(GOLDEN_EXPECTED).map_err(|_| ())?;
    let mut image = [0u16; GOLDEN_PIXELS];
    let mut scratch = Scratch::<GOLDEN_PIXELS>::new();
    for line in text.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        let left = line.split(" => ").next().unwrap_or("");
        let Some((k, pose, opts)) = parse_query(left) else {
            let _ = writeln!(out, "unparsable golden line: {line}");
            return Err(());
        };
        let start = k.checked_mul(2 * GOLDEN_PIXELS).ok_or(())?;
        let bytes = GOLDEN_IMAGES.get(start..start + 2 * GOLDEN_PIXELS).ok_or(())?;
        for (px, b) in image.iter_mut().zip(bytes.chunks_exact(2)) {
            *px = u16::from_le_bytes([b[0], b[1]]);
        }
        match classify(&pack, &image, Pose::from_millidegrees(pose), &opts, &mut scratch) {
            Ok(d) => {
                let _ = write!(
                    out,
                    "{left} => class={} bin={} aligned_max={} scores=",
                    d.class, d.bin, d.aligned_max
                );
                for s in d.scores() {
                    let _ = write!(out, " {}@{},{}", s.score, s.shift.dr, s.shift.dc);
                }
                let _ = writeln!(out);
            }
            Err(e) => {
                let _ = writeln!(out, "golden classify error: {e}");
                return Err(());
            }
        }
    }
    Ok(())
}

#[entry]
fn main() -> ! {
    if let Some(mut p) = cortex_m::Peripherals::take() {
        start_systick(&mut p.SYST);
    }
    let mut out = Buf::new();
    let mut timing = Buf::new();
    let ok = run(&mut out, &mut timing).is_ok()
        && run_golden(&mut out).is_ok()
        && run_reject5(&mut out, &mut timing).is_ok();
    if let Ok(mut stdout) = hio::hstdout() {
        let _ = stdout.write_all(out.as_bytes());
    }
    if let Ok(mut stderr) = hio::hstderr() {
        let _ = stderr.write_all(timing.as_bytes());
    }
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    // Only reached if the host ignores the exit request.
    loop {
        cortex_m::asm::bkpt();
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    if let Ok(mut stderr) = hio::hstderr() {
        let _ = writeln!(stderr, "panic: {info}");
    }
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::bkpt();
    }
}
