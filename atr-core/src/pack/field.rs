//! The pack's fixed layout, in one table: the byte ranges of the preamble and the
//! widths of the table entries, as `PACK_FORMAT.md` gives them (a test below reads
//! that file's tables and checks them against these constants). The reader
//! ([`super::Pack::from_bytes`]) and atr-model's writer both use these and no bare
//! offsets.
//!
//! ```text
//! offset  size  field
//! 0       4     MAGIC       "ATRP"
//! 4       2     VERSION     format version, u16 LE
//! 6       4     TOTAL_LEN   total length T in bytes, u32 LE, CRC included
//! 10      4     HEADER_LEN  header length H, u32 LE
//! 14      H     HEADER      postcard-encoded Header (from PREAMBLE_LEN)
//! ...           table blobs (little-endian), at offsets the header gives
//! T-4     4     crc(T)      CRC-32/ISO-HDLC, u32 LE, over bytes [0, T-4)
//! ```

use core::ops::Range;

/// A field: the byte range it occupies.
pub type Field = Range<usize>;

/// The four magic bytes.
pub const MAGIC: Field = 0..4;
/// The format version, `u16` LE.
pub const VERSION: Field = 4..6;
/// The total length of the pack in bytes, CRC included, `u32` LE.
pub const TOTAL_LEN: Field = 6..10;
/// The length of the postcard header in bytes, `u32` LE.
pub const HEADER_LEN: Field = 10..14;
/// Bytes before the postcard header: magic, version, total length, header length.
pub const PREAMBLE_LEN: usize = HEADER_LEN.end;
/// Bytes of the trailing CRC.
pub const CRC_LEN: usize = 4;
/// The smallest pack: a preamble and a CRC (and a header that cannot be empty,
/// which the header check refuses).
pub const MIN_LEN: usize = PREAMBLE_LEN + CRC_LEN;

/// The postcard header of a pack whose header length field says `header_len`.
pub const fn header(header_len: usize) -> Field {
    PREAMBLE_LEN..PREAMBLE_LEN.saturating_add(header_len)
}

/// The trailing CRC of a pack of `total` bytes (`total >= CRC_LEN`).
pub const fn crc(total: usize) -> Field {
    total.saturating_sub(CRC_LEN)..total
}

/// Blobs start at multiples of this many bytes (zero padding between them).
pub const BLOB_ALIGN: usize = 4;
/// Pixels per foreground-mask word.
pub const MASK_WORD_BITS: usize = 32;
/// Bytes per foreground-mask word (`u32` LE).
pub const MASK_WORD_WIDTH: usize = 4;
/// Bytes per rank-directory entry (`u16` LE).
pub const RANK_WIDTH: usize = 2;
/// Bytes per foreground start (`u32` LE).
pub const FG_START_WIDTH: usize = 4;
/// Bytes per background palette row (`u16` LE).
pub const BACKGROUND_WIDTH: usize = 2;
/// Bytes per QMSE mean (`u16` LE).
pub const QMSE_MEAN_WIDTH: usize = 2;
/// Bytes per QMSE base score (`i64` LE).
pub const QMSE_BASE_WIDTH: usize = 8;
/// Bytes per MPM base score (`i32` LE).
pub const MPM_BASE_WIDTH: usize = 4;
/// Bytes per QMSE rejection threshold (`i64` LE).
pub const QMSE_THRESHOLD_WIDTH: usize = 8;
/// Bytes per MPM rejection threshold (`i32` LE).
pub const MPM_THRESHOLD_WIDTH: usize = 4;
/// Bytes per MPM penalty in the palette (`i16` LE).
pub const PENALTY_WIDTH: usize = 2;
/// Penalties per MPM palette row, whatever nQ (levels above nQ hold 0).
pub const PALETTE_STRIDE: usize = 16;
/// Bytes per MPM palette row.
pub const PALETTE_ROW_LEN: usize = PALETTE_STRIDE * PENALTY_WIDTH;
/// Rows an MPM palette addressed by 1-byte indices always stores, so no index can
/// fall outside it.
pub const PALETTE_ROWS_WIDTH_1: usize = 256;

#[cfg(test)]
mod tests {
    //! `PACK_FORMAT.md` is the spec: its layout table and its table-entry widths
    //! must be the constants above, so neither can drift from the other.

    use super::*;

    const SPEC: &str = include_str!("../../PACK_FORMAT.md");

    /// The rows of the markdown table that follows `heading` (cells trimmed).
    fn table_after(heading: &str) -> Vec<Vec<String>> {
        let at = SPEC
            .find(heading)
            .unwrap_or_else(|| panic!("PACK_FORMAT.md has no {heading:?}"));
        SPEC[at..]
            .lines()
            .skip_while(|l| !l.starts_with('|'))
            .take_while(|l| l.starts_with('|'))
            .skip(2) // the column names and the --- row
            .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
            .collect()
    }

    /// The row of `rows` whose `col`-th cell names `name` (the name alone, or
    /// followed by a comma or a backquoted symbol).
    fn row<'a>(rows: &'a [Vec<String>], col: usize, name: &str) -> &'a [String] {
        rows.iter()
            .find(|r| {
                let c = &r[col];
                c == name || c.starts_with(&format!("{name},")) || c.starts_with(&format!("{name} `"))
            })
            .unwrap_or_else(|| panic!("PACK_FORMAT.md: no row {name:?}"))
    }

    #[test]
    fn layout_table_matches_the_fields() {
        let rows = table_after("## Layout");
        let fixed = [
            ("magic", MAGIC),
            ("format version", VERSION),
            ("total length", TOTAL_LEN),
            ("header length", HEADER_LEN),
        ];
        for (name, field) in &fixed {
            let r = row(&rows, 2, name);
            assert_eq!(r[0].parse::<usize>().ok(), Some(field.start), "offset of {name}");
            assert_eq!(r[1].parse::<usize>().ok(), Some(field.len()), "size of {name}");
        }
        // The preamble fields follow each other from offset 0: no gap, no overlap.
        assert_eq!(fixed[0].1.start, 0);
        for pair in fixed.windows(2) {
            assert_eq!(pair[0].1.end, pair[1].1.start, "{} then {}", pair[0].0, pair[1].0);
        }
        let h = row(&rows, 2, "header");
        assert_eq!(h[0].parse::<usize>().ok(), Some(PREAMBLE_LEN), "offset of the header");
        assert_eq!((h[1].as_str(), header(9)), ("`H`", PREAMBLE_LEN..PREAMBLE_LEN + 9));
        let c = row(&rows, 2, "CRC");
        assert_eq!(c[0], format!("`T - {CRC_LEN}`"), "offset of the CRC");
        assert_eq!(c[1].parse::<usize>().ok(), Some(CRC_LEN), "size of the CRC");
        assert_eq!(crc(100), 100 - CRC_LEN..100);
        assert!(SPEC.contains(&format!("at least {MIN_LEN} bytes")), "the smallest pack");
        assert!(
            SPEC.contains(&format!("`[{PREAMBLE_LEN} + H, T - {CRC_LEN})`")),
            "where blobs lie"
        );
        assert!(
            SPEC.contains(&format!("zero padding to {BLOB_ALIGN}-byte boundaries")),
            "blob alignment"
        );
    }

    #[test]
    fn tables_table_matches_the_entry_widths() {
        let rows = table_after("## Tables");
        let len = |name: &str| row(&rows, 0, &format!("`{name}`"))[2].clone();
        assert_eq!(len("mask"), format!("`N * W * {MASK_WORD_WIDTH}`"));
        assert_eq!(len("rank"), format!("`N * W * {RANK_WIDTH}`"));
        assert_eq!(len("fg_start"), format!("`(N + 1) * {FG_START_WIDTH}`"));
        assert_eq!(len("fg_index"), "`F * width`");
        assert_eq!(len("background"), format!("`N * {BACKGROUND_WIDTH}`"));
        assert_eq!(len("qmse_palette"), format!("`R * {QMSE_MEAN_WIDTH}`"));
        assert_eq!(
            len("mpm_palette"),
            format!(
                "width 1: `{PALETTE_ROWS_WIDTH_1} * {PALETTE_STRIDE} * {PENALTY_WIDTH}`; \
                 width 2: `R * {PALETTE_STRIDE} * {PENALTY_WIDTH}`"
            )
        );
        assert_eq!(len("qmse_base"), format!("`N * {QMSE_BASE_WIDTH}`"));
        assert_eq!(len("mpm_base"), format!("`N * {MPM_BASE_WIDTH}`"));
        assert_eq!(len("qmse_threshold"), format!("`N * {QMSE_THRESHOLD_WIDTH}`"));
        assert_eq!(len("mpm_threshold"), format!("`N * {MPM_THRESHOLD_WIDTH}`"));
        assert!(
            SPEC.contains(&format!("`W = ceil(P / {MASK_WORD_BITS})` mask words")),
            "mask word size"
        );
    }

    #[test]
    fn header_table_lists_every_blob_in_order() {
        // The blob rows of the header table, in order, are the fields of `Header::blobs`.
        let rows = table_after("## Header");
        let blobs: Vec<&str> = rows.iter().filter(|r| r[1] == "Blob").map(|r| r[0].as_str()).collect();
        assert_eq!(
            blobs,
            [
                "`mask`",
                "`rank`",
                "`fg_start`",
                "`fg_index`",
                "`background`",
                "`qmse_palette`",
                "`mpm_palette`",
                "`qmse_base`",
                "`mpm_base`",
                "`qmse_threshold`",
                "`mpm_threshold`",
                "`provenance`"
            ]
        );
        assert_eq!(blobs.len(), super::super::BLOBS);
        assert!(SPEC.contains(&format!("format version {}", super::super::FORMAT_VERSION)));
    }
}
