//! Why a byte string is not a valid pack: [`PackError`], one variant per check,
//! and the [`Table`] a table check names.

use super::MAX_PIXELS;
#[cfg(doc)]
use super::Pack;

/// A table of the pack, for error messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Table {
    /// The foreground bitmaps.
    Mask,
    /// The rank directories of the bitmaps.
    Rank,
    /// Where each template's foreground entries start.
    FgStart,
    /// The foreground pixels' palette rows.
    FgIndex,
    /// The templates' background palette rows.
    Background,
    /// The QMSE means per palette row.
    QmsePalette,
    /// The MPM penalty palette.
    MpmPalette,
    /// The QMSE all-background scores.
    QmseBase,
    /// The MPM all-background scores.
    MpmBase,
    /// The QMSE rejection thresholds.
    QmseThreshold,
    /// The MPM rejection thresholds.
    MpmThreshold,
    /// The provenance text.
    Provenance,
}

impl core::fmt::Display for Table {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Table::Mask => "foreground mask",
            Table::Rank => "foreground rank directory",
            Table::FgStart => "foreground start table",
            Table::FgIndex => "foreground palette indices",
            Table::Background => "background rows",
            Table::QmsePalette => "QMSE palette",
            Table::MpmPalette => "MPM palette",
            Table::QmseBase => "QMSE base scores",
            Table::MpmBase => "MPM base scores",
            Table::QmseThreshold => "QMSE thresholds",
            Table::MpmThreshold => "MPM thresholds",
            Table::Provenance => "provenance text",
        })
    }
}

/// Why a byte string is not a valid pack. Each variant names the check that failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum PackError {
    /// Fewer bytes than the preamble, or than the total length it declares.
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        found: usize,
    },
    /// The first four bytes are not "ATRP".
    BadMagic,
    /// A format version this core does not read (a newer writer, or an old one).
    UnsupportedVersion {
        /// Version in the pack.
        found: u16,
        /// The version this core reads.
        supported: u16,
    },
    /// The declared total length is smaller than a preamble plus CRC.
    BadTotalLength {
        /// Declared length.
        declared: u32,
    },
    /// More bytes than the declared total length ([`Pack::from_bytes`] only).
    TrailingBytes {
        /// Declared length.
        declared: usize,
        /// Bytes given.
        found: usize,
    },
    /// The CRC does not match: the pack is corrupted.
    BadCrc {
        /// CRC stored in the pack.
        stored: u32,
        /// CRC of the bytes.
        computed: u32,
    },
    /// The header does not decode (or its length field is wrong).
    BadHeader,
    /// Rows or columns zero, or more than [`MAX_PIXELS`] pixels.
    BadGeometry {
        /// Rows.
        rows: u16,
        /// Columns.
        cols: u16,
    },
    /// The pack holds no classes.
    NoClasses,
    /// A class name is empty.
    EmptyClassName {
        /// The class index.
        class: u8,
    },
    /// nQ outside 2..=16.
    BadLevels {
        /// nQ in the pack.
        n_levels: u8,
    },
    /// Bin size 0 or more than a turn.
    BadBinSize {
        /// Bin size in millidegrees.
        bin_mdeg: u32,
    },
    /// The bin count does not match the bin size.
    BinCountMismatch {
        /// `ceil(360 / bin)`.
        expected: u32,
        /// Bins in the pack.
        found: u16,
    },
    /// The floor ratio is above 1.0.
    BadFloor,
    /// No algorithm flag set, or an unknown one.
    BadAlgorithms {
        /// The flags.
        flags: u8,
    },
    /// A Q format or index width this core does not read.
    BadQFormat {
        /// The table.
        table: Table,
    },
    /// A blob lies outside the pack body or overlaps the header.
    BlobOutOfBounds {
        /// The table.
        table: Table,
    },
    /// A blob's length does not match the header's dimensions.
    BlobLength {
        /// The table.
        table: Table,
        /// Length the dimensions imply.
        expected: usize,
        /// Length in the header.
        found: usize,
    },
    /// A table entry outside its valid range.
    BadTableEntry {
        /// The table.
        table: Table,
        /// Entry index.
        index: usize,
    },
    /// The provenance text is not UTF-8.
    BadProvenance {
        /// Bytes of valid UTF-8 before the first bad one.
        valid_up_to: usize,
    },
}

impl core::fmt::Display for PackError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            PackError::Truncated { needed, found } => {
                write!(f, "truncated pack: {found} bytes, expected {needed}")
            }
            PackError::BadMagic => write!(f, "not a template pack: magic is not \"ATRP\""),
            PackError::UnsupportedVersion { found, supported } => write!(
                f,
                "pack format version {found}, this build reads version {supported}; rebuild it with host-gen pack"
            ),
            PackError::BadTotalLength { declared } => {
                write!(f, "pack declares a total length of {declared} bytes, too small")
            }
            PackError::TrailingBytes { declared, found } => {
                write!(f, "pack declares {declared} bytes but {found} were given")
            }
            PackError::BadCrc { stored, computed } => write!(
                f,
                "pack is corrupted: CRC-32 is {computed:#010x}, the pack says {stored:#010x}"
            ),
            PackError::BadHeader => write!(f, "pack header does not decode"),
            PackError::BadGeometry { rows, cols } => {
                write!(f, "pack geometry {rows} x {cols} is invalid (1..={MAX_PIXELS} pixels)")
            }
            PackError::NoClasses => write!(f, "pack holds no classes"),
            PackError::EmptyClassName { class } => write!(f, "class {class} has an empty name"),
            PackError::BadLevels { n_levels } => {
                write!(f, "nQ = {n_levels} is outside 2..=16")
            }
            PackError::BadBinSize { bin_mdeg } => {
                write!(f, "bin size {bin_mdeg} millidegrees is outside 1..=360000")
            }
            PackError::BinCountMismatch { expected, found } => {
                write!(f, "pack has {found} pose bins, its bin size implies {expected}")
            }
            PackError::BadFloor => write!(f, "quantization floor ratio is above 1"),
            PackError::BadAlgorithms { flags } => {
                write!(f, "algorithm flags {flags:#04x} are invalid (1 = QMSE, 2 = MPM)")
            }
            PackError::BadQFormat { table } => write!(f, "{table}: unsupported Q format or width"),
            PackError::BlobOutOfBounds { table } => write!(f, "{table} lies outside the pack body"),
            PackError::BlobLength { table, expected, found } => {
                write!(f, "{table} is {found} bytes, the pack's dimensions imply {expected}")
            }
            PackError::BadTableEntry { table, index } => {
                write!(f, "{table}: entry {index} is out of range")
            }
            PackError::BadProvenance { valid_up_to } => {
                write!(f, "provenance text is not UTF-8 after byte {valid_up_to}")
            }
        }
    }
}

impl core::error::Error for PackError {}
