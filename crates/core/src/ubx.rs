//! The UBX wire format, once: frame layout, the Fletcher checksum, the message
//! ids and bit fields coastnav reads and writes (u-blox interface description,
//! "UBX protocol": sync 0xB5 0x62, class, id, little-endian u16 length,
//! payload, 8-bit Fletcher checksum over class..payload). Decoding the payloads
//! is `ingest::ubx` (the `ublox` crate); this module is what the decoder, the
//! daemon's frame splitter and receiver set-up, and the simulator share.

/// The two sync characters that open every frame.
pub const SYNC: [u8; 2] = [0xb5, 0x62];
/// Sync, class, id and length before the payload, checksum after it.
pub const OVERHEAD: usize = 8;

/// A message's (class, id).
pub type MessageId = (u8, u8);
pub const NAV_PVT: MessageId = (0x01, 0x07);
pub const NAV_CLOCK: MessageId = (0x01, 0x22);
pub const RXM_SFRBX: MessageId = (0x02, 0x13);
pub const RXM_RAWX: MessageId = (0x02, 0x15);
pub const ACK_NAK: MessageId = (0x05, 0x00);
pub const ACK_ACK: MessageId = (0x05, 0x01);

/// RXM-RAWX layout: a 16-byte header, then 32 bytes per measurement.
pub const RAWX_HEADER_LEN: usize = 16;
pub const RAWX_MEAS_LEN: usize = 32;
/// RXM-RAWX recStat bits: leap seconds determined, clock reset applied.
pub const REC_LEAP_VALID: u8 = 0x01;
pub const REC_CLK_RESET: u8 = 0x02;
/// RXM-RAWX trkStat bits: pseudorange valid, carrier valid, half cycle resolved.
pub const TRK_PR_VALID: u8 = 0x01;
pub const TRK_CP_VALID: u8 = 0x02;
pub const TRK_HALF_CYCLE: u8 = 0x04;
/// gnssId and sigId of GPS L1 C/A.
pub const GNSS_GPS: u8 = 0;
pub const SIG_GPS_L1CA: u8 = 0;

/// The 8-bit Fletcher checksum over class, id, length and payload.
pub fn checksum(bytes: &[u8]) -> [u8; 2] {
    let (mut a, mut b) = (0u8, 0u8);
    for &x in bytes {
        a = a.wrapping_add(x);
        b = b.wrapping_add(a);
    }
    [a, b]
}

/// One complete frame around `payload`.
pub fn frame((class, id): MessageId, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + OVERHEAD);
    out.extend_from_slice(&SYNC);
    out.extend_from_slice(&[class, id]);
    out.extend_from_slice(&(payload.len() as u16).to_le_bytes());
    out.extend_from_slice(payload);
    let ck = checksum(&out[2..]);
    out.extend_from_slice(&ck);
    out
}

/// What the bytes at the start of a buffer are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scan {
    /// A whole frame of this many bytes, checksum verified.
    Frame(usize),
    /// Could become a frame: more bytes are needed to tell.
    NeedMore,
    /// Not a frame (no sync, a length above `max_payload`, a bad checksum).
    Plain,
}

/// Looks for a frame at the start of `b`; lengths above `max_payload` are not
/// taken as frames (a corrupt length must not hold the stream up).
pub fn scan(b: &[u8], max_payload: usize) -> Scan {
    if b.is_empty() || (b.len() < 6 && SYNC.starts_with(&b[..b.len().min(2)])) {
        return Scan::NeedMore;
    }
    if !b.starts_with(&SYNC) {
        return Scan::Plain;
    }
    let payload = u16::from_le_bytes([b[4], b[5]]) as usize;
    if payload > max_payload {
        return Scan::Plain;
    }
    let len = payload + OVERHEAD;
    if b.len() < len {
        return Scan::NeedMore;
    }
    if checksum(&b[2..len - 2]) != [b[len - 2], b[len - 1]] {
        return Scan::Plain;
    }
    Scan::Frame(len)
}

/// The (class, id) of a whole frame.
pub fn message_id(frame: &[u8]) -> Option<MessageId> {
    (frame.len() >= OVERHEAD && frame.starts_with(&SYNC)).then(|| (frame[2], frame[3]))
}

/// The receiver time of week (s) of a whole RXM-RAWX frame.
pub fn rawx_tow_s(frame: &[u8]) -> Option<f64> {
    if message_id(frame)? != RXM_RAWX || frame.len() < 6 + 8 + 2 {
        return None;
    }
    Some(f64::from_le_bytes(frame[6..14].try_into().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checksum_is_fletcher_over_class_to_payload() {
        // ACK-ACK of CFG-PRT, as in the u-blox interface description's example
        let f = frame(ACK_ACK, &[0x06, 0x00]);
        assert_eq!(f, [0xb5, 0x62, 0x05, 0x01, 0x02, 0x00, 0x06, 0x00, 0x0e, 0x37]);
        assert_eq!(scan(&f, 8192), Scan::Frame(10));
    }

    #[test]
    fn scan_tells_partial_plain_and_corrupt() {
        let f = frame(RXM_RAWX, &[0u8; 16]);
        assert_eq!(scan(&f[..5], 8192), Scan::NeedMore);
        assert_eq!(scan(&f[..20], 8192), Scan::NeedMore);
        assert_eq!(scan(b"$GPGGA", 8192), Scan::Plain);
        let mut bad = f.clone();
        *bad.last_mut().unwrap() ^= 1;
        assert_eq!(scan(&bad, 8192), Scan::Plain);
        assert_eq!(scan(&f, 8), Scan::Plain);
        assert_eq!(rawx_tow_s(&f), Some(0.0));
        assert_eq!(rawx_tow_s(&frame(NAV_PVT, &[0u8; 92])), None);
    }
}
