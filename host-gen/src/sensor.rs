//! The sensor's image former hand-off: float amplitude images to the `u16` linear
//! amplitudes atr-core takes.
//!
//! Two gain laws, as an image former would apply them:
//!
//! - [`Gain::Peak`] (the default, an automatic gain): `u16 = round(65535 * a / max a)`.
//!   Nothing saturates and quantization, which is relative to the image maximum,
//!   sees the full 16-bit resolution.
//! - [`Gain::Fixed`]`(g)`: `u16 = round(g * a)`, values above 65535 saturate at 65535
//!   and are counted; a frame brighter than the gain expects clips, as a real ADC
//!   would.
//!
//! Rounding is to nearest (half away from zero). Non-finite or negative inputs are
//! rejected before this point (see [`crate::io::npy::validate_amplitude`]); here they map
//! to 0 so the function is total.

use crate::image::Image;

/// Full scale of the core's input.
pub const FULL_SCALE: f64 = 65_535.0;

/// The gain law from float amplitude to `u16`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Gain {
    /// Scale each image so its maximum is 65535 (automatic gain).
    #[default]
    Peak,
    /// A fixed gain: counts per unit amplitude.
    Fixed(f64),
}

/// A converted frame.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorFrame {
    /// Row-major `u16` amplitudes.
    pub pixels: Vec<u16>,
    /// Pixels that clipped at 65535 (always 0 under [`Gain::Peak`]).
    pub saturated: usize,
    /// The gain applied, counts per unit amplitude (0 for an all-zero frame under
    /// [`Gain::Peak`]).
    pub gain: f64,
}

/// Converts `img` with `gain`.
///
/// ```
/// use host_gen::{image::Image, sensor::{to_u16, Gain}};
/// let img = Image { rows: 1, cols: 3, data: vec![0.0, 0.5, 2.0] };
/// assert_eq!(to_u16(&img, Gain::Peak).pixels, vec![0, 16384, 65535]);
/// let f = to_u16(&img, Gain::Fixed(40_000.0));
/// assert_eq!((f.pixels[1], f.pixels[2], f.saturated), (20000, 65535, 1));
/// ```
pub fn to_u16(img: &Image, gain: Gain) -> SensorFrame {
    let g = match gain {
        Gain::Peak => {
            let m = img
                .data
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::max);
            if m > 0.0 { FULL_SCALE / m } else { 0.0 }
        }
        Gain::Fixed(g) => g,
    };
    let mut saturated = 0;
    let pixels = img
        .data
        .iter()
        .map(|&a| {
            let v = a * g;
            if !(v.is_finite() && v > 0.0) {
                0
            } else if v.round() > FULL_SCALE {
                saturated += 1;
                u16::MAX
            } else {
                v.round() as u16
            }
        })
        .collect();
    SensorFrame {
        pixels,
        saturated,
        gain: g,
    }
}
