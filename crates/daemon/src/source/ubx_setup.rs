//! u-blox receiver set-up: enable the messages the engine needs (RXM-RAWX,
//! RXM-SFRBX, NAV-PVT) at a measurement rate, each message confirmed by UBX-ACK;
//! on F9-generation receivers also the constellations and signals the engine
//! uses ([`signal_messages`]), the widest set the receiver accepts.
//!
//! Sans-IO core ([`messages`], [`AckScanner`]) and one async driver ([`setup`])
//! over any byte stream (a serial port, or a TCP link to ser2net). Only the RAM
//! layer is written: nothing persists in the receiver, and a replugged receiver
//! (which has lost its RAM) is set up again by the serial source on reconnect.
//!
//! Frames are built with the `ublox` crate (0.10): `CfgValSetBuilder` with its
//! `CfgVal` keys, `CfgMsgAllPortsBuilder`, `CfgRateBuilder`; its checksum is the
//! UBX 8-bit Fletcher over class, id, length and payload.

use std::time::Duration;

use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use ublox::cfg_msg::{CfgMsgAllPorts, CfgMsgAllPortsBuilder};
use ublox::cfg_rate::{AlignmentToReferenceTime, CfgRate, CfgRateBuilder};
use ublox::cfg_val::CfgVal;
use ublox::nav_pvt::proto23::NavPvt;
use ublox::packets::cfg_val::{CfgLayerSet, CfgValSet, CfgValSetBuilder};
use ublox::proto23::{PacketRef, Proto23};
use ublox::rxm_rawx::RxmRawx;
use ublox::rxm_sfrbx::RxmSfrbx;
use ublox::{Parser, UbxPacket, UbxPacketMeta};

use coastnav_core::ubx::frame;

/// "ACK Message is sent as soon as possible but at least within one second"
/// (u-blox ZED-F9P Interface Description UBX-18010854, UBX-ACK-ACK / UBX-ACK-NAK).
pub const ACK_TIMEOUT_MS: u64 = 1000;

/// Default measurement period: 1 Hz, what the engine and its silence timeout expect.
pub const DEFAULT_RATE_MS: u16 = 1000;

/// Which configuration interface the receiver speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Generation {
    /// u-blox M8 (protocol <= 23): per-message UBX-CFG-MSG and UBX-CFG-RATE.
    M8,
    /// u-blox F9, M10, X20 (protocol >= 27): UBX-CFG-VALSET configuration keys.
    /// (CFG-MSG still works on F9 but was removed from M10/X20.)
    F9,
}

/// Which set-up a serial source sends (`setup=auto|f9|m8` in its source string).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetupMode {
    /// The F9 messages, and the M8 ones if the receiver does not know CFG-VALSET
    /// ([`setup_any`]; also `setup=true`).
    Auto,
    /// This generation's messages only: no fallback.
    Only(Generation),
}

/// One configuration message, framed, and what its ACK must name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigMessage {
    /// How errors name it, e.g. `CFG-VALSET CFG-MSGOUT-UBX_RXM_RAWX`.
    pub name: &'static str,
    pub class: u8,
    pub id: u8,
    /// The whole UBX frame: sync, class, id, length, payload, checksum.
    pub frame: Vec<u8>,
}

/// What a successful set-up did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SetupReport {
    pub generation: Generation,
    /// Names of the acknowledged messages, in the order sent.
    pub acked: Vec<&'static str>,
    /// Signal sets the receiver refused (UBX-ACK-NAK: signals it does not have),
    /// widest first; all of them refused, it keeps its own signal configuration.
    pub declined: Vec<&'static str>,
}

#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error("receiver rejected {message} (UBX-ACK-NAK)")]
    Nak { message: &'static str },
    #[error("no UBX-ACK for {message} within {timeout_ms} ms")]
    Timeout { message: &'static str, timeout_ms: u64 },
    #[error("port closed while waiting for the UBX-ACK of {message}")]
    Closed { message: &'static str },
    #[error("{message}: {source}")]
    Io {
        message: &'static str,
        #[source]
        source: std::io::Error,
    },
}

/// CFG-MSG port order (u-blox M8 protocol specification, UBX-CFG-MSG / port IDs):
/// I2C (DDC), UART1, UART2, USB, SPI, reserved. Output on UART1 and USB, once
/// per navigation solution.
const M8_PORT_RATES: [u8; 6] = [0, 1, 0, 1, 0, 0];

/// The configuration messages for `generation`, in the order they are sent.
///
/// F9 keys, CFG-MSGOUT-* (U1, messages per navigation solution) and CFG-RATE-MEAS
/// (U2, ms), checked against the `ublox` crate's table and SparkFun's
/// `u-blox_config_keys.h` (both transcribe the u-blox interface description):
/// UBX_RXM_RAWX_USB 0x209102a7, _UART1 0x209102a5; UBX_RXM_SFRBX_USB 0x20910234,
/// _UART1 0x20910232; UBX_NAV_PVT_USB 0x20910009, _UART1 0x20910007;
/// CFG-RATE-MEAS 0x30210001.
pub fn messages(generation: Generation, rate_ms: u16) -> Vec<ConfigMessage> {
    match generation {
        Generation::F9 => vec![
            valset(
                "CFG-VALSET CFG-MSGOUT-UBX_RXM_RAWX",
                &[CfgVal::MsgOutUbxRxmRawxUsb(1), CfgVal::MsgOutUbxRxmRawxUart1(1)],
            ),
            valset(
                "CFG-VALSET CFG-MSGOUT-UBX_RXM_SFRBX",
                &[CfgVal::MsgOutUbxRxmSfrbxUsb(1), CfgVal::MsgOutUbxRxmSfrbxUart1(1)],
            ),
            valset(
                "CFG-VALSET CFG-MSGOUT-UBX_NAV_PVT",
                &[CfgVal::MsgOutUbxNavPvtUsb(1), CfgVal::MsgOutUbxNavPvtUart1(1)],
            ),
            valset("CFG-VALSET CFG-RATE-MEAS", &[CfgVal::RateMeas(rate_ms)]),
        ],
        Generation::M8 => vec![
            cfg_msg::<RxmRawx>("CFG-MSG UBX-RXM-RAWX"),
            cfg_msg::<RxmSfrbx>("CFG-MSG UBX-RXM-SFRBX"),
            cfg_msg::<NavPvt>("CFG-MSG UBX-NAV-PVT"),
            cfg_rate(rate_ms),
        ],
    }
}

/// CFG-SIGNAL-* keys, type L (one byte, 1 = enabled), from the u-blox interface
/// descriptions (ZED-F9P UBX-18010854 and ZED-X20P UBX-23006991, CFG-SIGNAL);
/// the F9 ones as the `ublox` crate's table has them, the L5 / E5a / B3I ones (X20
/// and the L5 variants only) as SparkFun's `u-blox_config_keys.h` and pyubx2's
/// configuration database transcribe them.
mod signal_key {
    pub const GPS_ENA: u32 = 0x1031_001f;
    pub const GPS_L1CA_ENA: u32 = 0x1031_0001;
    pub const GPS_L2C_ENA: u32 = 0x1031_0003;
    pub const GPS_L5_ENA: u32 = 0x1031_0004;
    pub const GAL_ENA: u32 = 0x1031_0021;
    pub const GAL_E1_ENA: u32 = 0x1031_0007;
    pub const GAL_E5A_ENA: u32 = 0x1031_0009;
    pub const GAL_E5B_ENA: u32 = 0x1031_000a;
    pub const BDS_ENA: u32 = 0x1031_0022;
    /// B1I, B2I (F9 only), B3I (X20).
    pub const BDS_B1_ENA: u32 = 0x1031_000d;
    pub const BDS_B2_ENA: u32 = 0x1031_000e;
    pub const BDS_B3_ENA: u32 = 0x1031_0010;
    pub const QZSS_ENA: u32 = 0x1031_0024;
    pub const QZSS_L1CA_ENA: u32 = 0x1031_0012;
    pub const QZSS_L2C_ENA: u32 = 0x1031_0015;
}

/// The signal sets the engine can use, widest first: each receiver family's
/// bands (issue 17: X20 L1/L2/L5 and E1/E5a/E5b; F9 L1/L2 and E1/E5b; one band
/// for M10 and the other single-band parts), with BeiDou B1I (+B3I on the X20, +B2I
/// on the F9: the engine's pairs) and QZSS L1C/A (+L2C) beside. Only enables: GLONASS and the signals not named are left as the
/// receiver has them. A receiver NAKs a set naming a signal it lacks, so the
/// first set it acknowledges is its widest (F9: changing signals restarts the
/// GNSS subsystem, a second or so without measurements).
const SIGNAL_SETS: [(&str, &[u32]); 3] = {
    use signal_key::*;
    [
        (
            "CFG-VALSET CFG-SIGNAL GPS L1/L2/L5, Galileo E1/E5a/E5b, BeiDou B1I/B3I, QZSS L1/L2 (X20)",
            &[
                GPS_ENA,
                GPS_L1CA_ENA,
                GPS_L2C_ENA,
                GPS_L5_ENA,
                GAL_ENA,
                GAL_E1_ENA,
                GAL_E5A_ENA,
                GAL_E5B_ENA,
                BDS_ENA,
                BDS_B1_ENA,
                BDS_B3_ENA,
                QZSS_ENA,
                QZSS_L1CA_ENA,
                QZSS_L2C_ENA,
            ],
        ),
        (
            "CFG-VALSET CFG-SIGNAL GPS L1/L2, Galileo E1/E5b, BeiDou B1I/B2I, QZSS L1/L2 (F9)",
            &[
                GPS_ENA,
                GPS_L1CA_ENA,
                GPS_L2C_ENA,
                GAL_ENA,
                GAL_E1_ENA,
                GAL_E5B_ENA,
                BDS_ENA,
                BDS_B1_ENA,
                BDS_B2_ENA,
                QZSS_ENA,
                QZSS_L1CA_ENA,
                QZSS_L2C_ENA,
            ],
        ),
        (
            "CFG-VALSET CFG-SIGNAL GPS L1, Galileo E1, BeiDou B1I, QZSS L1 (single band)",
            &[
                GPS_ENA,
                GPS_L1CA_ENA,
                GAL_ENA,
                GAL_E1_ENA,
                BDS_ENA,
                BDS_B1_ENA,
                QZSS_ENA,
                QZSS_L1CA_ENA,
            ],
        ),
    ]
};

/// The signal-set alternatives for `generation`, widest first (M8: none, its
/// CFG-GNSS is another message and its one band is all it has).
pub fn signal_messages(generation: Generation) -> Vec<ConfigMessage> {
    match generation {
        Generation::F9 => SIGNAL_SETS
            .iter()
            .map(|(name, keys)| valset_enable(name, keys))
            .collect(),
        Generation::M8 => Vec::new(),
    }
}

/// A RAM-layer CFG-VALSET setting each one-byte key to 1 (payload: version 0,
/// layers, two reserved bytes, then key (U4, little-endian) and value pairs).
fn valset_enable(name: &'static str, keys: &[u32]) -> ConfigMessage {
    let mut payload = vec![0u8, CfgLayerSet::RAM.bits(), 0, 0];
    for key in keys {
        payload.extend_from_slice(&key.to_le_bytes());
        payload.push(1);
    }
    ConfigMessage {
        name,
        class: CfgValSet::CLASS,
        id: CfgValSet::ID,
        frame: frame((CfgValSet::CLASS, CfgValSet::ID), &payload),
    }
}

fn valset(name: &'static str, values: &[CfgVal]) -> ConfigMessage {
    let mut frame = Vec::new();
    // RAM only: the receiver's saved configuration (BBR, flash) stays the user's.
    CfgValSetBuilder {
        version: 0,
        layers: CfgLayerSet::RAM,
        reserved1: 0,
        cfg_data: values,
    }
    .extend_to(&mut frame);
    ConfigMessage {
        name,
        class: CfgValSet::CLASS,
        id: CfgValSet::ID,
        frame,
    }
}

fn cfg_msg<T: UbxPacketMeta>(name: &'static str) -> ConfigMessage {
    let frame = CfgMsgAllPortsBuilder::set_rate_for::<T>(M8_PORT_RATES).into_packet_bytes();
    ConfigMessage {
        name,
        class: CfgMsgAllPorts::CLASS,
        id: CfgMsgAllPorts::ID,
        frame: frame.to_vec(),
    }
}

fn cfg_rate(rate_ms: u16) -> ConfigMessage {
    let frame = CfgRateBuilder {
        measure_rate_ms: rate_ms,
        // One navigation solution per measurement; aligned to GPS time, the
        // engine's time scale.
        nav_rate: 1,
        time_ref: AlignmentToReferenceTime::Gps,
    }
    .into_packet_bytes();
    ConfigMessage {
        name: "CFG-RATE",
        class: CfgRate::CLASS,
        id: CfgRate::ID,
        frame: frame.to_vec(),
    }
}

/// An acknowledgement seen in the receiver's output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ack {
    /// UBX-ACK-ACK (0x05 0x01) for the message of this class and id.
    Ack { class: u8, id: u8 },
    /// UBX-ACK-NAK (0x05 0x00).
    Nak { class: u8, id: u8 },
}

/// Finds UBX-ACK frames in a byte stream that also carries everything else the
/// receiver outputs (NMEA, RAWX, ...), whatever the chunking.
pub struct AckScanner {
    parser: Parser<Vec<u8>, Proto23>,
}

impl Default for AckScanner {
    fn default() -> Self {
        Self::new()
    }
}

impl AckScanner {
    pub fn new() -> Self {
        AckScanner {
            parser: Parser::default(),
        }
    }

    /// The acknowledgements completed by `bytes`, in stream order.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Ack> {
        let mut acks = Vec::new();
        let mut it = self.parser.consume_ubx(bytes);
        while let Some(item) = it.next() {
            match item {
                Ok(UbxPacket::Proto23(PacketRef::AckAck(a))) => acks.push(Ack::Ack {
                    class: a.class(),
                    id: a.msg_id(),
                }),
                Ok(UbxPacket::Proto23(PacketRef::AckNak(n))) => acks.push(Ack::Nak {
                    class: n.class(),
                    id: n.msg_id(),
                }),
                // Other messages and broken frames are not ours to judge here.
                _ => {}
            }
        }
        acks
    }
}

/// Send each message of `generation` and wait for its ACK ([`ACK_TIMEOUT_MS`]).
/// Everything read from the receiver meanwhile is appended to `passthrough`
/// (the caller forwards it: a source delivers every byte it received).
pub async fn setup<S>(
    stream: &mut S,
    generation: Generation,
    rate_ms: u16,
    passthrough: &mut Vec<u8>,
) -> Result<SetupReport, SetupError>
where
    S: AsyncRead + AsyncWrite + Unpin,
{
    let mut scanner = AckScanner::new();
    let mut acked = Vec::new();
    for msg in messages(generation, rate_ms) {
        send_and_wait(stream, &mut scanner, &msg, passthrough).await?;
        acked.push(msg.name);
    }
    let mut declined = Vec::new();
    for msg in signal_messages(generation) {
        match send_and_wait(stream, &mut scanner, &msg, passthrough).await {
            Ok(()) => {
                acked.push(msg.name);
                break;
            }
            Err(SetupError::Nak { message }) => declined.push(message),
            Err(e) => return Err(e),
        }
    }
    if !declined.is_empty() && declined.len() == SIGNAL_SETS.len() {
        tracing::warn!(
            "receiver refused every signal set; it keeps its own: {}",
            declined.join("; ")
        );
    }
    Ok(SetupReport {
        generation,
        acked,
        declined,
    })
}

async fn send_and_wait<S>(
    stream: &mut S,
    scanner: &mut AckScanner,
    msg: &ConfigMessage,
    passthrough: &mut Vec<u8>,
) -> Result<(), SetupError>
where
    S: AsyncRead + AsyncWrite + Unpin,
{
    let io = |source| SetupError::Io {
        message: msg.name,
        source,
    };
    stream.write_all(&msg.frame).await.map_err(io)?;
    stream.flush().await.map_err(io)?;
    wait_ack(stream, scanner, msg, passthrough).await
}

/// The set-up `mode` asks for: [`setup_any`] or [`setup`] of one generation.
pub async fn setup_mode<S>(
    stream: &mut S,
    mode: SetupMode,
    rate_ms: u16,
    passthrough: &mut Vec<u8>,
) -> Result<SetupReport, SetupError>
where
    S: AsyncRead + AsyncWrite + Unpin,
{
    match mode {
        SetupMode::Auto => setup_any(stream, rate_ms, passthrough).await,
        SetupMode::Only(generation) => setup(stream, generation, rate_ms, passthrough).await,
    }
}

/// F9-generation set-up, and if the receiver does not know CFG-VALSET (NAK or no
/// answer to the first message), the M8 one.
pub async fn setup_any<S>(stream: &mut S, rate_ms: u16, passthrough: &mut Vec<u8>) -> Result<SetupReport, SetupError>
where
    S: AsyncRead + AsyncWrite + Unpin,
{
    match setup(stream, Generation::F9, rate_ms, passthrough).await {
        Err(SetupError::Nak { message } | SetupError::Timeout { message, .. })
            if message == messages(Generation::F9, rate_ms)[0].name =>
        {
            tracing::debug!("receiver does not take {message}; trying the M8 messages");
            setup(stream, Generation::M8, rate_ms, passthrough).await
        }
        other => other,
    }
}

async fn wait_ack<S>(
    stream: &mut S,
    scanner: &mut AckScanner,
    msg: &ConfigMessage,
    passthrough: &mut Vec<u8>,
) -> Result<(), SetupError>
where
    S: AsyncRead + Unpin,
{
    let deadline = tokio::time::Instant::now() + Duration::from_millis(ACK_TIMEOUT_MS);
    let mut buf = [0u8; 1024];
    loop {
        let n = match tokio::time::timeout_at(deadline, stream.read(&mut buf)).await {
            Err(_) => {
                return Err(SetupError::Timeout {
                    message: msg.name,
                    timeout_ms: ACK_TIMEOUT_MS,
                })
            }
            Ok(Ok(0)) => return Err(SetupError::Closed { message: msg.name }),
            Ok(Ok(n)) => n,
            Ok(Err(source)) => {
                return Err(SetupError::Io {
                    message: msg.name,
                    source,
                })
            }
        };
        passthrough.extend_from_slice(&buf[..n]);
        // Each message is sent only after the previous one was answered, so an
        // ACK for this class/id is this message's (the F9 VALSETs share one id).
        for ack in scanner.push(&buf[..n]) {
            match ack {
                Ack::Ack { class, id } if (class, id) == (msg.class, msg.id) => return Ok(()),
                Ack::Nak { class, id } if (class, id) == (msg.class, msg.id) => {
                    return Err(SetupError::Nak { message: msg.name })
                }
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use coastnav_core::ubx::{ACK_ACK, ACK_NAK, NAV_PVT};

    #[test]
    fn ack_scanner_finds_acks_across_chunks_and_noise() {
        let mut stream = b"$GPGGA,noise*00\r\n".to_vec();
        stream.extend(frame(ACK_ACK, &[0x06, 0x8a]));
        stream.extend(frame(NAV_PVT, &[0u8; 92]));
        stream.extend(frame(ACK_NAK, &[0x06, 0x01]));
        let mut scanner = AckScanner::new();
        let mut acks = Vec::new();
        for chunk in stream.chunks(3) {
            acks.extend(scanner.push(chunk));
        }
        assert_eq!(
            acks,
            [Ack::Ack { class: 0x06, id: 0x8a }, Ack::Nak { class: 0x06, id: 0x01 }]
        );
    }

    #[test]
    fn ack_with_bad_checksum_is_ignored() {
        let mut ack = frame(ACK_ACK, &[0x06, 0x8a]);
        *ack.last_mut().unwrap() ^= 0xff;
        assert!(AckScanner::new().push(&ack).is_empty());
    }

    #[test]
    fn every_message_is_a_valid_frame() {
        for generation in [Generation::M8, Generation::F9] {
            for msg in messages(generation, 200).into_iter().chain(signal_messages(generation)) {
                let payload = &msg.frame[6..msg.frame.len() - 2];
                assert_eq!(frame((msg.class, msg.id), payload), msg.frame, "{}", msg.name);
            }
        }
    }
}
