//! The receiver's own bytes for gpsd clients, as gpsd 3.22's raw hook
//! (gpsd.c `raw_report`) passes each packet its lexer read: textual packets
//! (NMEA) verbatim to clients with `raw` 1 or 2 or `nmea`; binary packets (UBX
//! frames) verbatim for `raw` 2, as a lower-case hex dump and CR LF for `raw` 1
//! (`gpsd_hexdump`). The engine thread cuts its input into packets with the
//! daemon's one UBX framing ([`FrameSplitter`]) and broadcasts them; it never
//! waits for a client, and cuts nothing while no client wants raw bytes.

use std::sync::Arc;

use tokio::sync::broadcast;

use crate::render::gpsd::Watch;
use crate::source::frames::FrameSplitter;

/// The longest textual packet passed through, bytes: gpsd's lexer takes NMEA
/// sentences of up to `NMEA_MAX` (102, gpsd.h: the spec's 82 and receivers'
/// longer ones) and drops longer lines.
const MAX_SENTENCE: usize = 102;

/// One packet of the receiver's stream.
#[derive(Debug, Clone, PartialEq)]
pub enum RawPacket {
    /// A whole UBX frame, checksum verified.
    Binary(Vec<u8>),
    /// An NMEA sentence (`$`/`!` .. CR LF, checksum verified when it has one).
    Text(Vec<u8>),
}

impl RawPacket {
    /// Append what a client with these WATCH settings receives of it (gpsd's
    /// `raw_report`): nothing, the packet, or its hex line.
    pub fn append_for(&self, watch: &Watch, out: &mut Vec<u8>) {
        match self {
            RawPacket::Text(t) if watch.raw > 0 || watch.nmea => out.extend_from_slice(t),
            RawPacket::Binary(b) if watch.raw > 1 => out.extend_from_slice(b),
            RawPacket::Binary(b) if watch.raw == 1 => out.extend_from_slice(hex_line(b).as_bytes()),
            _ => {}
        }
    }
}

/// Whether a client with these settings takes any raw packet of the device at `path`.
pub fn wants_raw(watch: &Watch, path: &str) -> bool {
    watch.subscribed(path) && (watch.raw > 0 || watch.nmea)
}

/// gpsd's `gpsd_hexdump` of a packet, then CR LF.
pub fn hex_line(bytes: &[u8]) -> String {
    const HEX: &[u8; 16] = b"0123456789abcdef";
    let mut s = String::with_capacity(2 * bytes.len() + 2);
    for &b in bytes {
        s.push(HEX[usize::from(b >> 4)] as char);
        s.push(HEX[usize::from(b & 0x0f)] as char);
    }
    s + "\r\n"
}

/// The engine thread's side: its input bytes in, packets broadcast.
#[derive(Debug)]
pub struct RawTap {
    tx: broadcast::Sender<Arc<RawPacket>>,
    frames: FrameSplitter,
    /// The text line being read between frames.
    line: Vec<u8>,
}

impl RawTap {
    pub fn new(tx: broadcast::Sender<Arc<RawPacket>>) -> Self {
        RawTap {
            tx,
            frames: FrameSplitter::default(),
            line: Vec::with_capacity(MAX_SENTENCE),
        }
    }

    /// Pass the packets `bytes` complete to the raw clients; never blocks.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.tx.receiver_count() == 0 {
            // nobody wants them: no work, and no half packet kept for later
            self.frames.finish();
            self.line.clear();
            return;
        }
        self.frames.push(bytes);
        while let Some(piece) = self.frames.next_piece() {
            if piece.frame {
                self.line.clear();
                self.send(RawPacket::Binary(piece.bytes));
            } else {
                self.text(&piece.bytes);
            }
        }
    }

    fn text(&mut self, bytes: &[u8]) {
        for &b in bytes {
            if self.line.is_empty() && b != b'$' && b != b'!' {
                continue; // between sentences: not a textual packet
            }
            self.line.push(b);
            if b == b'\n' {
                let line = std::mem::replace(&mut self.line, Vec::with_capacity(MAX_SENTENCE));
                if is_sentence(&line) {
                    self.send(RawPacket::Text(line));
                }
            } else if self.line.len() > MAX_SENTENCE {
                self.line.clear();
            }
        }
    }

    fn send(&self, p: RawPacket) {
        // no receivers left is not an error: the packet is simply not wanted
        let _ = self.tx.send(Arc::new(p));
    }
}

/// An NMEA 0183 sentence: printable ASCII, CR LF (or LF) at the end, and a
/// `*hh` checksum (XOR of the characters between `$`/`!` and `*`) when present.
fn is_sentence(line: &[u8]) -> bool {
    let body = line.strip_suffix(b"\n").unwrap_or(line);
    let body = body.strip_suffix(b"\r").unwrap_or(body);
    if body.len() < 2 || !body.iter().all(|b| (0x20..0x7f).contains(b)) {
        return false;
    }
    match body.iter().rposition(|&b| b == b'*') {
        Some(star) => {
            let sum = body[1..star].iter().fold(0u8, |a, b| a ^ b);
            std::str::from_utf8(&body[star + 1..])
                .ok()
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .is_some_and(|h| h == sum && body.len() == star + 3)
        }
        None => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::gpsd::{parse_requests, Request};
    use coastnav_core::ubx::{frame, NAV_PVT};

    const GGA: &[u8] = b"$GPGGA,092750.000,5321.6802,N,00630.3372,W,1,8,1.03,61.7,M,55.2,M,,*76\r\n";

    fn watch(req: &str) -> Watch {
        let mut w = Watch::default();
        match parse_requests(req).remove(0) {
            Ok(Request::Watch(u)) => w.apply(&u),
            other => panic!("{other:?}"),
        }
        w
    }

    fn packets(stream: &[u8], step: usize) -> Vec<RawPacket> {
        let (tx, mut rx) = broadcast::channel(4096);
        let mut tap = RawTap::new(tx);
        for chunk in stream.chunks(step) {
            tap.push(chunk);
        }
        std::iter::from_fn(|| rx.try_recv().ok().map(|p| (*p).clone())).collect()
    }

    #[test]
    fn frames_and_sentences_come_out_whole() {
        let pvt = frame(NAV_PVT, &[7u8; 92]);
        let mut stream = b"junk\r\n".to_vec();
        stream.extend(GGA);
        stream.extend(&pvt);
        stream.extend(b"$GPGSA,A,3*00\r\n"); // bad checksum: dropped, as gpsd's lexer does
        stream.extend(b"$GPTXT,01,01,02,cut by a fra");
        stream.extend(&pvt);
        stream.extend(b"$GPTXT,no checksum\r\n");
        for step in [1, 5, 4096] {
            assert_eq!(
                packets(&stream, step),
                [
                    RawPacket::Text(GGA.to_vec()),
                    RawPacket::Binary(pvt.clone()),
                    RawPacket::Binary(pvt.clone()),
                    RawPacket::Text(b"$GPTXT,no checksum\r\n".to_vec()),
                ],
                "step {step}"
            );
        }
    }

    /// Garbage with frames and sentences in it, in chunks of every size: no
    /// panic, and every packet out is whole (checksums verified), the frames in
    /// it found.
    #[test]
    fn garbage_gives_only_whole_packets() {
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = move || {
            // xorshift64
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let pvt = frame(NAV_PVT, &[7u8; 92]);
        let mut stream = Vec::new();
        for k in 0..200 {
            let junk: Vec<u8> = (0..next() % 40).map(|_| next() as u8).collect();
            stream.extend(junk);
            // sync bytes, NMEA starts and line ends among the junk
            stream.extend([[0xb5, 0x62].as_slice(), b"$", b"\r\n", b"!AIVDM,"][k % 4]);
            if k % 3 == 0 {
                stream.extend(&pvt);
            }
            if k % 7 == 0 {
                stream.extend(GGA);
            }
        }
        for step in [1, 3, 64, 1000] {
            let out = packets(&stream, step);
            for p in &out {
                match p {
                    RawPacket::Binary(b) => {
                        assert_eq!(
                            coastnav_core::ubx::scan(b, 8192),
                            coastnav_core::ubx::Scan::Frame(b.len())
                        )
                    }
                    RawPacket::Text(t) => assert!(is_sentence(t) && t.ends_with(b"\n"), "{t:?}"),
                }
            }
            let frames = out.iter().filter(|p| **p == RawPacket::Binary(pvt.clone())).count();
            // junk may swallow a frame's sync; never more than a few
            assert!(frames >= 60, "step {step}: {frames} of 67 frames");
        }
    }

    #[test]
    fn nothing_is_cut_without_receivers() {
        let (tx, rx) = broadcast::channel(4);
        let mut tap = RawTap::new(tx);
        drop(rx);
        let pvt = frame(NAV_PVT, &[7u8; 92]);
        tap.push(&pvt[..50]);
        let mut rx = tap.tx.subscribe();
        // the half frame before the subscription is not kept: the next frame is whole
        tap.push(&pvt[50..]);
        tap.push(&pvt);
        assert_eq!(*rx.try_recv().unwrap(), RawPacket::Binary(pvt));
        assert!(rx.try_recv().is_err());
    }

    fn for_client(p: &RawPacket, w: &Watch) -> Option<Vec<u8>> {
        let mut out = Vec::new();
        p.append_for(w, &mut out);
        (!out.is_empty()).then_some(out)
    }

    /// gpsd.c `raw_report`, mode by mode.
    #[test]
    fn each_mode_gets_what_gpsd_sends() {
        let ack = RawPacket::Binary(frame(coastnav_core::ubx::ACK_ACK, &[0x06, 0x00]));
        let text = RawPacket::Text(GGA.to_vec());
        let raw2 = watch("?WATCH={\"raw\":2}");
        let raw1 = watch("?WATCH={\"raw\":1}");
        let nmea = watch("?WATCH={\"nmea\":true}");
        let json = watch("?WATCH={\"json\":true}");
        assert_eq!(
            for_client(&ack, &raw2).unwrap(),
            [0xb5, 0x62, 0x05, 0x01, 0x02, 0x00, 0x06, 0x00, 0x0e, 0x37]
        );
        assert_eq!(for_client(&ack, &raw1).unwrap(), b"b5620501020006000e37\r\n");
        assert_eq!(for_client(&ack, &nmea), None);
        assert_eq!(for_client(&ack, &json), None);
        for w in [&raw2, &raw1, &nmea] {
            assert_eq!(for_client(&text, w).as_deref(), Some(GGA));
        }
        assert_eq!(for_client(&text, &json), None);
        assert!(wants_raw(&raw1, "/dev/x") && wants_raw(&nmea, "/dev/x") && !wants_raw(&json, "/dev/x"));
        let off = watch("?WATCH={\"enable\":false,\"raw\":2}");
        assert!(!wants_raw(&off, "/dev/x"));
    }
}
