//! Freestanding no_std probe for atr-core (x86_64 Linux, no libc, no allocator).
//!
//! This is the only code in the project that needs `unsafe`: the process entry
//! point, the two syscalls and the memory intrinsics a libc would otherwise supply.

#![no_std]
#![no_main]
#![no_builtins]

use atr_core::{Algorithm, AutoOptions, Options, Pack, Pose, Scratch, classify, classify_auto};
use core::fmt::Write;

static PACK: &[u8] = include_bytes!("../data/probe.atrpack");
static IMAGE: &[u8] = include_bytes!("../data/probe_image.u16le");
const PIXELS: usize = 51 * 51;
/// Estimated pose of the embedded image, millidegrees.
const POSE_MDEG: i64 = 127_500;

core::arch::global_asm!(
    ".globl _start",
    "_start:",
    "xor ebp, ebp",
    "and rsp, -16",
    "call probe_main",
    "ud2",
);

/// A fixed-capacity text buffer (no allocator).
struct Buf {
    bytes: [u8; 2048],
    len: usize,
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

fn run(out: &mut Buf) -> Result<(), ()> {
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
        match classify(&pack, &image, Pose::from_millidegrees(POSE_MDEG), &opts, &mut scratch) {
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
        match classify_auto(&pack, &image, &opts, &AutoOptions::DEFAULT, &mut scratch) {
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
            }
            Err(e) => {
                let _ = writeln!(out, "classify error: {e}");
                return Err(());
            }
        }
    }
    Ok(())
}

#[unsafe(no_mangle)]
extern "C" fn probe_main() -> ! {
    let mut out = Buf {
        bytes: [0; 2048],
        len: 0,
    };
    let code = if run(&mut out).is_ok() { 0 } else { 1 };
    write_stdout(out.bytes.get(..out.len).unwrap_or(&[]));
    exit(code)
}

fn write_stdout(bytes: &[u8]) {
    // SAFETY: write(1, ptr, len) on a valid buffer; the kernel reads `len` bytes.
    unsafe {
        core::arch::asm!("syscall", inlateout("rax") 1isize => _, in("rdi") 1, in("rsi") bytes.as_ptr(),
            in("rdx") bytes.len(), lateout("rcx") _, lateout("r11") _, options(nostack));
    }
}

fn exit(code: i32) -> ! {
    // SAFETY: exit_group(code) never returns.
    unsafe { core::arch::asm!("syscall", in("rax") 231, in("rdi") code, options(noreturn, nostack)) }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    exit(101)
}

/// Never called with panic = abort; some core objects still name it.
#[unsafe(no_mangle)]
extern "C" fn rust_eh_personality() {}

// Memory intrinsics (no libc). `#![no_builtins]` keeps LLVM from turning these
// loops back into calls to themselves.

/// # Safety
/// The usual memcpy contract.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memcpy(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    let mut i = 0;
    while i < n {
        unsafe { *dst.add(i) = *src.add(i) };
        i += 1;
    }
    dst
}

/// # Safety
/// The usual memmove contract.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memmove(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    if (dst as usize) < (src as usize) {
        let mut i = 0;
        while i < n {
            unsafe { *dst.add(i) = *src.add(i) };
            i += 1;
        }
    } else {
        let mut i = n;
        while i > 0 {
            i -= 1;
            unsafe { *dst.add(i) = *src.add(i) };
        }
    }
    dst
}

/// # Safety
/// The usual memset contract.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memset(dst: *mut u8, c: i32, n: usize) -> *mut u8 {
    let mut i = 0;
    while i < n {
        unsafe { *dst.add(i) = c as u8 };
        i += 1;
    }
    dst
}

/// # Safety
/// The usual memcmp contract.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    let mut i = 0;
    while i < n {
        let (x, y) = unsafe { (*a.add(i), *b.add(i)) };
        if x != y {
            return i32::from(x) - i32::from(y);
        }
        i += 1;
    }
    0
}

/// # Safety
/// The usual bcmp contract.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    unsafe { memcmp(a, b, n) }
}
