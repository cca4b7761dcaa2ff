//! One classification: align, quantize, pick the pose bin, score every class of the
//! bin (optionally over registration shifts), declare the lowest score.
//!
//! The caller owns all memory: a [`Scratch`] whose pixel capacity is a const
//! generic (`Scratch<2601>` for 51 x 51 images: 10,512 bytes). Nothing here
//! allocates, and nothing can panic: every size is checked up front and returned
//! as a [`ClassifyError`].
//!
//! ```
//! assert_eq!(atr_core::Scratch::<2601>::bytes(), 10_512);
//! ```

use crate::align::align;
use crate::pack::{MAX_CLASSES, PackView};
use crate::pose::Pose;
use crate::quantize::quantize;
use crate::shift::{Shift, best_shift, foreground};
use crate::{mpm, qmse};

/// The largest registration search radius, pixels.
pub const MAX_SHIFT: u8 = 3;

/// A template-matching algorithm (with the `serde` feature, spelled "qmse" and
/// "mpm", as its `Display`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Algorithm {
    /// Quantized mean square error.
    Qmse,
    /// Multinomial pattern matching.
    Mpm,
}

impl core::fmt::Display for Algorithm {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Algorithm::Qmse => "qmse",
            Algorithm::Mpm => "mpm",
        })
    }
}

/// How to classify.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Options {
    /// Which algorithm scores.
    pub algorithm: Algorithm,
    /// Registration search radius `s`: shifts `-s..=s` in rows and columns (0..=3).
    pub max_shift: u8,
}

/// Caller-owned working memory for images of up to `N` pixels.
pub struct Scratch<const N: usize> {
    /// The aligned image; after quantization, reused for the list of pixels
    /// above level 1.
    aligned: [u16; N],
    levels: [u8; N],
    /// The MPM shift search's table of penalty changes.
    deltas: mpm::DeltaTable,
}

impl<const N: usize> Scratch<N> {
    /// Zeroed scratch; `const` so it can live in a `static` on a target.
    pub const fn new() -> Self {
        Self {
            aligned: [0; N],
            levels: [0; N],
            deltas: mpm::DeltaTable::new(),
        }
    }
    /// Bytes this scratch occupies.
    pub const fn bytes() -> usize {
        core::mem::size_of::<Self>()
    }
    /// The quantized levels of the last classification.
    pub fn levels(&self) -> &[u8] {
        &self.levels
    }
}

impl<const N: usize> Default for Scratch<N> {
    fn default() -> Self {
        Self::new()
    }
}

/// One class's best score and the shift that gave it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ClassScore {
    /// Integer score in the algorithm's units (see [`crate::qmse`], [`crate::mpm`]).
    pub score: i64,
    /// The best registration shift.
    pub shift: Shift,
}

/// The result of one classification.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Decision {
    /// The declared class index (lowest score; ties to the lowest index).
    pub class: u8,
    /// The pose bin the estimated pose picked.
    pub bin: u16,
    /// The algorithm that scored.
    pub algorithm: Algorithm,
    /// The maximum of the aligned image (0: the image was all zero, every pixel
    /// quantized to level 1; the decision is still made, and the host warns).
    pub aligned_max: u16,
    /// The pack's rejection threshold for (`bin`, `class`) and the algorithm
    /// (`None`: never reject). See [`Decision::accepted`].
    pub threshold: Option<i64>,
    n_classes: u8,
    scores: [ClassScore; MAX_CLASSES],
}

impl Decision {
    /// Every class's score, in class-index order.
    pub fn scores(&self) -> &[ClassScore] {
        self.scores.get(..usize::from(self.n_classes)).unwrap_or(&[])
    }
    /// Whether the aligned image was all zero.
    pub fn zero_image(&self) -> bool {
        self.aligned_max == 0
    }
    /// The declared class's score (the lowest).
    pub fn best_score(&self) -> i64 {
        self.scores.get(usize::from(self.class)).map_or(i64::MAX, |s| s.score)
    }
    /// Whether the declared class is accepted: its score is at most the pack's
    /// threshold for (`bin`, `class`), or the pack never rejects there. When false
    /// the decision is "unknown" (a target outside the library); `class` still
    /// names the best class.
    pub fn accepted(&self) -> bool {
        self.threshold.is_none_or(|t| self.best_score() <= t)
    }
}

/// Why a classification could not run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ClassifyError {
    /// The image has a different pixel count from the pack's geometry.
    ImageSize {
        /// Pixels the pack expects (rows x cols).
        expected: usize,
        /// Pixels given.
        found: usize,
    },
    /// The scratch holds fewer pixels than the pack's images.
    ScratchTooSmall {
        /// Pixels needed.
        needed: usize,
        /// Pixel capacity of the scratch.
        capacity: usize,
    },
    /// The pack has no tables for the requested algorithm.
    AlgorithmNotInPack {
        /// The algorithm asked for.
        algorithm: Algorithm,
    },
    /// The registration search radius is above [`MAX_SHIFT`].
    ShiftTooLarge {
        /// Radius asked for.
        requested: u8,
    },
}

impl core::fmt::Display for ClassifyError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ClassifyError::ImageSize { expected, found } => {
                write!(f, "image has {found} pixels, the pack's images have {expected}")
            }
            ClassifyError::ScratchTooSmall { needed, capacity } => {
                write!(f, "scratch holds {capacity} pixels, the pack needs {needed}")
            }
            ClassifyError::AlgorithmNotInPack { algorithm } => {
                write!(f, "the pack holds no {algorithm} tables")
            }
            ClassifyError::ShiftTooLarge { requested } => {
                write!(f, "shift search radius {requested} is above the maximum {MAX_SHIFT}")
            }
        }
    }
}

impl core::error::Error for ClassifyError {}

/// Classifies one image (`rows x cols` linear amplitudes, row-major) whose
/// estimated pose is `pose`.
///
/// ```
/// # use atr_core::*;
/// # fn demo(pack: &PackView, image: &[u16]) -> Result<(), ClassifyError> {
/// let mut scratch = Scratch::<2601>::new();
/// let opts = Options { algorithm: Algorithm::Mpm, max_shift: 0 };
/// let d = classify(pack, image, Pose::from_millidegrees(42_000), &opts, &mut scratch)?;
/// let name = pack.class_name(usize::from(d.class));
/// # Ok(()) }
/// ```
pub fn classify<const N: usize>(
    pack: &PackView<'_>,
    image: &[u16],
    pose: Pose,
    opts: &Options,
    scratch: &mut Scratch<N>,
) -> Result<Decision, ClassifyError> {
    let (rows, cols, pixels) = (pack.rows(), pack.cols(), pack.pixels());
    if image.len() != pixels {
        return Err(ClassifyError::ImageSize {
            expected: pixels,
            found: image.len(),
        });
    }
    if N < pixels {
        return Err(ClassifyError::ScratchTooSmall {
            needed: pixels,
            capacity: N,
        });
    }
    if !pack.has(opts.algorithm) {
        return Err(ClassifyError::AlgorithmNotInPack {
            algorithm: opts.algorithm,
        });
    }
    if opts.max_shift > MAX_SHIFT {
        return Err(ClassifyError::ShiftTooLarge {
            requested: opts.max_shift,
        });
    }
    let h = pack.header();
    let aligned = scratch.aligned.get_mut(..pixels).unwrap_or(&mut []);
    align(image, rows, cols, pose, aligned);
    let levels = scratch.levels.get_mut(..pixels).unwrap_or(&mut []);
    let info = quantize(aligned, h.n_levels, h.floor_q32, levels);
    // A validated pack has ceil(360/b) bins, so the wrapped pose's bin exists.
    let bin = (pose.bin(h.bin_mdeg) as usize).min(pack.n_bins().saturating_sub(1));

    let n_classes = pack.n_classes().min(MAX_CLASSES);
    let mut scores = [ClassScore {
        score: i64::MAX,
        shift: Shift::default(),
    }; MAX_CLASSES];
    // The aligned values are dead after quantization: reuse the buffer for the
    // positions of the pixels above level 1.
    let positions = aligned;
    if opts.max_shift == 0 {
        score_unshifted(
            pack,
            opts.algorithm,
            bin,
            levels,
            positions,
            scores.get_mut(..n_classes).unwrap_or(&mut []),
        );
    } else {
        let fg = foreground(levels, rows, cols, opts.max_shift, positions);
        let rows_in_use = h.palette_rows as usize;
        let mpm_lower = match opts.algorithm {
            Algorithm::Mpm => mpm::lower_bounds(pack.mpm_palette(), rows_in_use, h.n_levels),
            Algorithm::Qmse => [0; 17],
        };
        // The change table's 256-entry blocks serve 1-byte rows only.
        let table = (opts.algorithm == Algorithm::Mpm
            && h.index_width == 1
            && mpm::delta_table(pack.mpm_palette(), rows_in_use, h.n_levels, &mut scratch.deltas))
        .then_some(&scratch.deltas);
        for (class, slot) in scores.iter_mut().enumerate().take(n_classes) {
            let template = pack.template(bin, class);
            let (score, shift) = match opts.algorithm {
                Algorithm::Qmse => {
                    let d = qmse::QmseDeltas::new(template, pack.qmse_palette(), h.qmse_frac_bits, h.n_levels);
                    best_shift(&fg, levels, opts.max_shift, pack.qmse_base(bin, class), &d)
                }
                Algorithm::Mpm => {
                    let d = mpm::MpmDeltas::new(template, pack.mpm_palette(), &mpm_lower, table);
                    best_shift(&fg, levels, opts.max_shift, i64::from(pack.mpm_base(bin, class)), &d)
                }
            };
            *slot = ClassScore { score, shift };
        }
    }
    // Lowest score wins; ties go to the lowest class index.
    let mut declared = 0usize;
    for (class, s) in scores.iter().enumerate().take(n_classes) {
        if scores.get(declared).is_some_and(|b| s.score < b.score) {
            declared = class;
        }
    }
    Ok(Decision {
        class: declared as u8,
        bin: bin as u16,
        algorithm: opts.algorithm,
        aligned_max: info.max,
        threshold: pack.threshold(opts.algorithm, bin, declared),
        n_classes: n_classes as u8,
        scores,
    })
}

/// Scores every class of `bin` at shift (0, 0) into `scores`: from the
/// all-background base plus the pixels above level 1.
fn score_unshifted(
    pack: &PackView<'_>,
    algorithm: Algorithm,
    bin: usize,
    levels: &[u8],
    positions: &mut [u16],
    scores: &mut [ClassScore],
) {
    let h = pack.header();
    let mut n_fg = 0usize;
    for (p, &l) in levels.iter().enumerate() {
        if let Some(slot) = positions.get_mut(n_fg) {
            *slot = p as u16;
        }
        n_fg = n_fg.wrapping_add(usize::from(l > 1));
    }
    let fg = positions.get(..n_fg).unwrap_or(&[]);
    for (class, slot) in scores.iter_mut().enumerate() {
        let template = pack.template(bin, class);
        let score = match algorithm {
            Algorithm::Qmse => qmse::score_sparse(
                &template,
                pack.qmse_palette(),
                pack.qmse_base(bin, class),
                levels,
                fg,
                h.qmse_frac_bits,
            ),
            Algorithm::Mpm => i64::from(mpm::score_sparse(
                &template,
                pack.mpm_palette(),
                pack.mpm_base(bin, class),
                levels,
                fg,
            )),
        };
        *slot = ClassScore {
            score,
            shift: Shift::default(),
        };
    }
}
