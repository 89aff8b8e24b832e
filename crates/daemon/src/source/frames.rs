//! The stream's one UBX framing on the daemon's side (`coastnav_core::ubx::scan`):
//! a byte stream cut at frame boundaries without changing a byte. The replay
//! paces by its RXM-RAWX frames; the gpsd raw tap passes its frames through.

use coastnav_core::ubx::{self, Scan};

/// The longest payload taken as a frame: RXM-RAWX with 255 measurements is 8176
/// bytes. A longer "frame" is passed on as plain bytes (it is never a RAWX).
const MAX_PAYLOAD: usize = 8192;

/// One piece of the stream: a whole UBX frame or a run of other bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    pub bytes: Vec<u8>,
    /// A whole UBX frame, checksum verified (otherwise bytes between frames).
    pub frame: bool,
    /// The receiver time of week of an RXM-RAWX frame, s.
    pub rawx_tow_s: Option<f64>,
}

/// Splits a byte stream at UBX frame boundaries without changing a byte:
/// the concatenation of the pieces is the input.
#[derive(Debug, Default)]
pub struct FrameSplitter {
    buf: Vec<u8>,
    start: usize,
}

impl FrameSplitter {
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.drain(..self.start);
        self.start = 0;
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete piece; `None` when more bytes are needed.
    pub fn next_piece(&mut self) -> Option<Piece> {
        let rest = &self.buf[self.start..];
        match ubx::scan(rest, MAX_PAYLOAD) {
            Scan::Frame(len) => {
                let rawx_tow_s = ubx::rawx_tow_s(&rest[..len]);
                Some(self.take(len, true, rawx_tow_s))
            }
            Scan::NeedMore => None,
            Scan::Plain => {
                // up to the next candidate sync byte
                let len = rest
                    .iter()
                    .skip(1)
                    .position(|&b| b == ubx::SYNC[0])
                    .map_or(rest.len(), |p| p + 1);
                Some(self.take(len, false, None))
            }
        }
    }

    /// End of stream: whatever is left (an incomplete frame), unchanged.
    pub fn finish(&mut self) -> Vec<u8> {
        let rest = self.buf.split_off(self.start);
        self.buf.clear();
        self.start = 0;
        rest
    }

    fn take(&mut self, len: usize, frame: bool, rawx_tow_s: Option<f64>) -> Piece {
        let bytes = self.buf[self.start..self.start + len].to_vec();
        self.start += len;
        Piece {
            bytes,
            frame,
            rawx_tow_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use coastnav_core::ubx::{frame, NAV_PVT, RXM_RAWX};

    fn rawx(tow_s: f64) -> Vec<u8> {
        let mut payload = vec![0u8; 16];
        payload[..8].copy_from_slice(&tow_s.to_le_bytes());
        frame(RXM_RAWX, &payload)
    }

    #[test]
    fn splitting_keeps_every_byte_and_finds_rawx() {
        let mut stream = b"$GPGGA,junk*00\r\n".to_vec();
        stream.extend(rawx(100.0));
        stream.extend([ubx::SYNC[0], ubx::SYNC[1], 0x01]); // a broken header
        stream.extend(frame(NAV_PVT, &[7u8; 92]));
        stream.extend(rawx(101.0));
        let mut bad = rawx(102.0);
        *bad.last_mut().unwrap() ^= 0xff; // bad checksum: plain bytes
        stream.extend(&bad);
        // bytes enough to complete the broken header's claimed length (354)
        stream.extend([0u8; 400]);
        stream.extend(&rawx(103.0)[..10]); // truncated at the end
        for step in [1, 7, 4096] {
            let mut s = FrameSplitter::default();
            let mut out = Vec::new();
            let (mut tows, mut frames) = (Vec::new(), 0);
            for chunk in stream.chunks(step) {
                s.push(chunk);
                while let Some(p) = s.next_piece() {
                    tows.extend(p.rawx_tow_s);
                    frames += usize::from(p.frame);
                    out.extend(p.bytes);
                }
            }
            out.extend(s.finish());
            assert_eq!(out, stream, "step {step}");
            assert_eq!(tows, [100.0, 101.0], "step {step}");
            assert_eq!(frames, 3, "step {step}");
        }
    }
}
