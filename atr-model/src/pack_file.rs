//! Reading a pack file (`*.atrpack`) without holding more of it than a pack can be:
//! the preamble first, whose declared total length ([`Pack::declared_len`]) says how
//! many bytes the pack is, then those bytes only. A regular file whose size is not
//! the declared length is refused before the rest is read, with the error
//! [`Pack::from_bytes`] gives for the whole file's bytes when the file is too short
//! ([`PackError::Truncated`]), and [`PackError::TrailingBytes`] when it is longer
//! (where `from_bytes` would first have checked the declared part). So a 1 GB file
//! that is no pack costs a few bytes of memory, not 1 GB, and the one a pack
//! declares is all a valid pack ever costs (at most 4 GiB: the length is a `u32`).

use std::io::{self, Read};
use std::path::Path;

use atr_core::pack::PREAMBLE_LEN;
use atr_core::{Pack, PackError};

/// Why a pack file could not be read.
#[derive(Debug)]
pub enum PackFileError {
    /// The file could not be opened or read.
    Io(io::Error),
    /// The bytes are not a valid pack (or not of the declared length).
    Pack(PackError),
}

impl From<io::Error> for PackFileError {
    fn from(e: io::Error) -> Self {
        PackFileError::Io(e)
    }
}

impl From<PackError> for PackFileError {
    fn from(e: PackError) -> Self {
        PackFileError::Pack(e)
    }
}

/// Reads the pack file `path` and validates it with [`Pack::from_bytes`]: its bytes,
/// or the error (the caller names the file). See the [module docs](self) for what is
/// read before a file is refused.
pub fn read(path: &Path) -> Result<Vec<u8>, PackFileError> {
    let file = std::fs::File::open(path)?;
    let meta = file.metadata()?;
    // A pipe or a device has no size to check; its bytes are read up to the
    // declared length, and any after it counted, not kept.
    let size = meta.is_file().then_some(meta.len());
    read_from(file, size)
}

/// [`read`] from `reader`, whose size in bytes is `size` if known.
pub fn read_from(mut reader: impl Read, size: Option<u64>) -> Result<Vec<u8>, PackFileError> {
    let mut bytes = Vec::with_capacity(PREAMBLE_LEN);
    reader.by_ref().take(PREAMBLE_LEN as u64).read_to_end(&mut bytes)?;
    let declared = Pack::declared_len(&bytes)?;
    let found = |n: u64| usize::try_from(n).unwrap_or(usize::MAX);
    match size {
        Some(n) if n < declared as u64 => {
            return Err(PackError::Truncated {
                needed: declared,
                found: found(n),
            }
            .into());
        }
        Some(n) if n > declared as u64 => {
            return Err(PackError::TrailingBytes {
                declared,
                found: found(n),
            }
            .into());
        }
        _ => {}
    }
    let rest = declared.saturating_sub(bytes.len());
    if size.is_some() {
        // A file of the declared size: room for it at once. A stream's buffer grows
        // with what arrives.
        bytes
            .try_reserve_exact(rest)
            .map_err(|_| io::Error::from(io::ErrorKind::OutOfMemory))?;
    }
    reader.by_ref().take(rest as u64).read_to_end(&mut bytes)?;
    Pack::from_bytes(&bytes)?;
    if size.is_none() {
        let after = io::copy(&mut reader, &mut io::sink())?;
        if after > 0 {
            return Err(PackError::TrailingBytes {
                declared,
                found: found((declared as u64).saturating_add(after)),
            }
            .into());
        }
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    const PROBE: &[u8] = include_bytes!("../../probe/data/probe.atrpack");

    /// A reader that counts the bytes taken from it.
    struct Counted<R> {
        inner: R,
        taken: u64,
    }

    impl<R: Read> Read for Counted<R> {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            let n = self.inner.read(buf)?;
            self.taken += n as u64;
            Ok(n)
        }
    }

    fn counted<R: Read>(inner: R) -> Counted<R> {
        Counted { inner, taken: 0 }
    }

    fn pack_err(r: Result<Vec<u8>, PackFileError>) -> PackError {
        match r {
            Err(PackFileError::Pack(e)) => e,
            other => panic!("expected a pack error, got {other:?}"),
        }
    }

    #[test]
    fn a_valid_pack_reads_whole_from_a_file_or_a_stream() {
        for size in [Some(PROBE.len() as u64), None] {
            let mut r = counted(PROBE);
            assert_eq!(read_from(&mut r, size).unwrap(), PROBE, "{size:?}");
            assert_eq!(r.taken, PROBE.len() as u64);
        }
    }

    #[test]
    fn a_file_longer_than_its_pack_is_refused_after_the_preamble() {
        // A valid pack followed by 4 GiB of junk: refused having read 14 bytes.
        let junk = 4u64 << 30;
        let size = PROBE.len() as u64 + junk;
        let mut r = counted(PROBE.chain(io::repeat(0xA5).take(junk)));
        assert_eq!(
            pack_err(read_from(&mut r, Some(size))),
            PackError::TrailingBytes {
                declared: PROBE.len(),
                found: size as usize,
            }
        );
        assert_eq!(r.taken, PREAMBLE_LEN as u64);
        // Too short: the error from_bytes gives for the whole file, also after 14 bytes.
        let short = &PROBE[..PROBE.len() - 100];
        let mut r = counted(short);
        assert_eq!(
            pack_err(read_from(&mut r, Some(short.len() as u64))),
            Pack::from_bytes(short).unwrap_err()
        );
        assert_eq!(r.taken, PREAMBLE_LEN as u64);
    }

    #[test]
    fn a_stream_of_unknown_size_gets_the_errors_of_its_whole_bytes() {
        // The bytes after the pack are counted, not kept.
        let after = 1u64 << 20;
        let mut r = counted(PROBE.chain(io::repeat(0).take(after)));
        assert_eq!(
            pack_err(read_from(&mut r, None)),
            PackError::TrailingBytes {
                declared: PROBE.len(),
                found: PROBE.len() + after as usize,
            }
        );
        // A corrupted pack in a stream: from_bytes's error, as for the whole bytes.
        let mut flipped = PROBE.to_vec();
        flipped[200] ^= 1;
        assert_eq!(
            pack_err(read_from(&flipped[..], None)),
            Pack::from_bytes(&flipped).unwrap_err()
        );
        // A preamble that is no pack's.
        assert_eq!(
            pack_err(read_from(&b"PK\x03\x04 not a pack, a zip file"[..], None)),
            PackError::BadMagic
        );
    }
}
