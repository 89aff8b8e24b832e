//! gzip, recognised by its magic bytes wherever a file or stream is read
//! (RFC 1952: 1f 8b; several members are one stream, as `cat a.gz b.gz`).

use std::io::{self, BufRead, BufReader, Read, Write};

use flate2::bufread::MultiGzDecoder;

/// The first two bytes of every gzip member (RFC 1952, 2.3.1).
pub const MAGIC: [u8; 2] = [0x1f, 0x8b];

pub fn is_gzip(head: &[u8]) -> bool {
    head.starts_with(&MAGIC)
}

/// A stream as it is, or through the decompressor when it starts with gzip's magic.
pub enum MaybeGz<R: BufRead> {
    Plain(R),
    Gz(BufReader<MultiGzDecoder<R>>),
}

/// Peeks at `r` (nothing is consumed) and decompresses when it is gzip.
pub fn maybe_gz<R: BufRead>(mut r: R) -> io::Result<MaybeGz<R>> {
    Ok(if is_gzip(r.fill_buf()?) {
        MaybeGz::Gz(BufReader::with_capacity(64 * 1024, MultiGzDecoder::new(r)))
    } else {
        MaybeGz::Plain(r)
    })
}

impl<R: BufRead> Read for MaybeGz<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self {
            MaybeGz::Plain(r) => r.read(buf),
            MaybeGz::Gz(r) => r.read(buf),
        }
    }
}

impl<R: BufRead> BufRead for MaybeGz<R> {
    fn fill_buf(&mut self) -> io::Result<&[u8]> {
        match self {
            MaybeGz::Plain(r) => r.fill_buf(),
            MaybeGz::Gz(r) => r.fill_buf(),
        }
    }

    fn consume(&mut self, n: usize) {
        match self {
            MaybeGz::Plain(r) => r.consume(n),
            MaybeGz::Gz(r) => r.consume(n),
        }
    }
}

/// gzip at the best compression, with fixed settings (no file name, no time
/// stamp), so the same bytes always give the same file (shipped sessions).
pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    enc.write_all(bytes).expect("writing to memory");
    enc.finish().expect("writing to memory")
}

/// The inverse of [`gzip`] (multi-member streams accepted).
pub fn gunzip(bytes: &[u8]) -> io::Result<Vec<u8>> {
    let mut out = Vec::new();
    MultiGzDecoder::new(bytes).read_to_end(&mut out)?;
    Ok(out)
}

/// `bytes` as they are, or gunzipped when they are gzip.
pub fn gunzip_if_gzip(bytes: Vec<u8>) -> io::Result<Vec<u8>> {
    if is_gzip(&bytes) {
        gunzip(&bytes)
    } else {
        Ok(bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_and_gzip_read_the_same() {
        let text = b"RINEX and UBX alike\n".repeat(1000);
        let mut plain = Vec::new();
        maybe_gz(&text[..]).unwrap().read_to_end(&mut plain).unwrap();
        let mut unz = Vec::new();
        let two = [gzip(&text[..500]), gzip(&text[500..])].concat();
        maybe_gz(&two[..]).unwrap().read_to_end(&mut unz).unwrap();
        assert_eq!(plain, text);
        assert_eq!(unz, text);
        assert_eq!(gunzip_if_gzip(gzip(b"x")).unwrap(), b"x");
    }
}
