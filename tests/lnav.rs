//! LNAV decoding against real u-blox recordings: every decoded ephemeris is compared with the
//! RINEX nav file RTKLIB convbin produced from the same stream, field by field, to one LSB.
//! The RINEX side is read by the crate's own nav reader, so this cross-checks two
//! independent decoders (LNAV bits vs RINEX text).

mod common;

use coastnav_core::gnss::constants::GPS_PI;
use coastnav_core::gnss::ephemeris::GpsEphemeris;
use coastnav_core::gnss::lnav::{LnavDecoder, LnavError, LnavOutput, LnavStats, WordPolarity};
use coastnav_core::ingest::rinex::nav::{read_nav, NavData};

const COLDSTART_UBX: &str = "nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz";
const COLDSTART_NAV: &str = "nav-solutions_data/16dBatt_no_interference_coldstart.nav";
const X20P_UBX: &str = "rtklibexplorer_GNSS_IMU/gnss_1730.ubx.gz";
/// GPS week of 2025-04-25, the cold-start recording.
const COLDSTART_WEEK: u32 = 2363;

fn coldstart_nav() -> NavData {
    read_nav(&common::data(COLDSTART_NAV)).expect("read nav file")
}

/// One GPS RXM-SFRBX frame: PRN and its ten words.
struct Frame {
    prn: u8,
    words: Vec<u32>,
}

fn gps_frames(rel: &str) -> Vec<Frame> {
    gps_frames_of(rel, true)
}

fn gps_frames_of(rel: &str, l1ca_only: bool) -> Vec<Frame> {
    let bytes = common::data_bytes(rel);
    let mut parser = ublox::ParserBuilder::new().with_vec_buffer();
    let mut frames = Vec::new();
    let mut it = parser.consume_ubx(&bytes);
    while let Some(packet) = it.next() {
        if let Ok(ublox::UbxPacket::Proto23(ublox::proto23::PacketRef::RxmSfrbx(s))) = packet {
            // sigId (byte 2, "reserved1" in ublox 0.10) 0 is L1C/A; X20 also sends L2C/L5 CNAV.
            if s.gnss_id() == 0 && (s.reserved1() == 0 || !l1ca_only) {
                frames.push(Frame {
                    prn: s.sv_id(),
                    words: s.dwrd().collect(),
                });
            }
        }
    }
    frames
}

/// Decode all frames, returning the outputs and the decoder's counts.
fn decode_all(frames: &[Frame], polarity: WordPolarity, week: u32) -> (Vec<LnavOutput>, LnavStats) {
    let mut decoder = LnavDecoder::with_polarity(polarity);
    let outputs = frames
        .iter()
        .filter_map(|f| decoder.push(f.prn, &f.words, week).ok().flatten())
        .collect();
    (outputs, decoder.stats())
}

fn ephemerides(outputs: &[LnavOutput]) -> Vec<GpsEphemeris> {
    outputs
        .iter()
        .filter_map(|o| match o {
            LnavOutput::Ephemeris(e) => Some(*e),
            LnavOutput::IonoUtc(..) => None,
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Field comparison
// ---------------------------------------------------------------------------------------------

/// Ratio of |decoded - rinex| to the tolerance: one LSB of the broadcast field, or the 12
/// significant digits RINEX prints, whichever is larger. <= 1 passes.
fn lsb_ratio(decoded: f64, rinex: f64, lsb: f64) -> f64 {
    let tol = lsb.max(rinex.abs() * 1e-11);
    (decoded - rinex).abs() / tol
}

fn p2(n: i32) -> f64 {
    2f64.powi(n)
}

/// Compare one LNAV-decoded ephemeris with the one `read_nav` built from the RINEX record;
/// returns the worst LSB ratio.
fn compare(eph: &GpsEphemeris, rin: &GpsEphemeris) -> f64 {
    let sc = GPS_PI;
    let checks: [(&str, f64, f64, f64); 22] = [
        ("af0", eph.af0_s, rin.af0_s, p2(-31)),
        ("af1", eph.af1_s_per_s, rin.af1_s_per_s, p2(-43)),
        ("af2", eph.af2_s_per_s2, rin.af2_s_per_s2, p2(-55)),
        ("iode", f64::from(eph.iode), f64::from(rin.iode), 1.0),
        ("crs", eph.crs_m, rin.crs_m, p2(-5)),
        ("delta_n", eph.delta_n_radps, rin.delta_n_radps, p2(-43) * sc),
        ("m0", eph.m0_rad, rin.m0_rad, p2(-31) * sc),
        ("cuc", eph.cuc_rad, rin.cuc_rad, p2(-29)),
        ("e", eph.e, rin.e, p2(-33)),
        ("cus", eph.cus_rad, rin.cus_rad, p2(-29)),
        ("sqrt_a", eph.sqrt_a_sqrtm, rin.sqrt_a_sqrtm, p2(-19)),
        ("toe", eph.toe_s, rin.toe_s, 16.0),
        ("cic", eph.cic_rad, rin.cic_rad, p2(-29)),
        ("omega0", eph.omega0_rad, rin.omega0_rad, p2(-31) * sc),
        ("cis", eph.cis_rad, rin.cis_rad, p2(-29)),
        ("i0", eph.i0_rad, rin.i0_rad, p2(-31) * sc),
        ("crc", eph.crc_m, rin.crc_m, p2(-5)),
        ("omega", eph.omega_rad, rin.omega_rad, p2(-31) * sc),
        ("omega_dot", eph.omega_dot_radps, rin.omega_dot_radps, p2(-43) * sc),
        ("idot", eph.idot_radps, rin.idot_radps, p2(-43) * sc),
        ("tgd", eph.tgd_s, rin.tgd_s, p2(-31)),
        ("iodc", f64::from(eph.iodc), f64::from(rin.iodc), 1.0),
    ];
    let mut worst = 0.0f64;
    for (name, ours, theirs, lsb) in checks {
        let r = lsb_ratio(ours, theirs, lsb);
        assert!(
            r <= 1.0,
            "G{:02} {name}: decoded {ours:e} vs RINEX {theirs:e} ({r} LSB)",
            eph.prn
        );
        worst = worst.max(r);
    }
    assert_eq!(eph.week, rin.week, "G{:02} week", eph.prn);
    assert_eq!(eph.health, rin.health, "G{:02} health", eph.prn);
    // Both sides hold the URA table's upper bound: LNAV from the index, read_nav from the
    // smallest index covering the metres RTKLIB printed.
    assert_eq!(eph.ura_m, rin.ura_m, "G{:02} URA", eph.prn);
    assert_eq!(eph.fit_interval_h, rin.fit_interval_h, "G{:02} fit interval", eph.prn);
    assert!(eph.toc().diff_s(&rin.toc()).abs() < 1e-6, "G{:02} toc", eph.prn);
    worst
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[test]
fn ublox_complements_whole_words() {
    let frames = gps_frames(COLDSTART_UBX);
    let count = |p| decode_all(&frames, p, COLDSTART_WEEK).1;
    let whole = count(WordPolarity::WholeWordComplemented);
    let data_only = count(WordPolarity::DataDeinverted);
    let on_air = count(WordPolarity::AsTransmitted);
    println!("coldstart: whole word complemented {whole:?}");
    println!("coldstart: data de-inverted only  {data_only:?}");
    println!("coldstart: as transmitted          {on_air:?}");
    assert!(whole.parity_failures * 10 < data_only.parity_failures);
    assert!(whole.parity_failures * 10 < on_air.parity_failures);
}

#[test]
fn coldstart_ephemerides_match_rinex() {
    let frames = gps_frames(COLDSTART_UBX);
    let nav = coldstart_nav();
    let records = &nav.ephemerides;
    let (outputs, stats) = decode_all(&frames, WordPolarity::WholeWordComplemented, COLDSTART_WEEK);
    let ephs = ephemerides(&outputs);
    println!("coldstart: {} GPS SFRBX frames, {stats:?}", frames.len());
    println!(
        "coldstart: {} ephemerides, {} RINEX GPS records ({:?})",
        ephs.len(),
        records.len(),
        nav.skipped
    );
    assert!(!ephs.is_empty(), "no ephemeris decoded");
    assert!(!records.is_empty(), "no GPS record read");

    let mut worst = 0.0f64;
    for rec in records {
        let eph = ephs
            .iter()
            .find(|e| e.prn == rec.prn && e.iode == rec.iode && e.toe_s == rec.toe_s)
            .unwrap_or_else(|| panic!("G{:02} IODE {} not decoded", rec.prn, rec.iode));
        worst = worst.max(compare(eph, rec));
    }
    for eph in &ephs {
        let known = records.iter().any(|r| r.prn == eph.prn && eph.iode == r.iode);
        assert!(known, "G{:02} IODE {} decoded but not in RINEX", eph.prn, eph.iode);
    }
    println!("coldstart: worst field difference {worst:.3} LSB");
}

/// The SV ID (page) of a subframe 4, read straight from u-blox's words (data bits
/// 29..6 of each 30-bit word, inverted when the previous word's D30 is set):
/// independent of the decoder under test.
fn subframe4_page(words: &[u32]) -> Option<u32> {
    let data = |k: usize| {
        let w = words[k] & 0x3fff_ffff;
        if words[k - 1] & 1 == 1 {
            w ^ 0x3fff_ffc0
        } else {
            w
        }
    };
    (words.len() >= 3 && (data(1) >> 8) & 7 == 4).then(|| (data(2) >> 22) & 0x3f)
}

/// The cold start's 9 minutes hold no subframe 4 page 18 (SV ID 56: broadcast
/// every 12.5 min), as a scan of its raw words shows, and the decoder must then
/// give no ionosphere/UTC parameters; it finds the pages that are there.
#[test]
fn coldstart_holds_no_page_18_and_none_is_decoded() {
    let frames = gps_frames(COLDSTART_UBX);
    let pages: std::collections::BTreeSet<u32> = frames.iter().filter_map(|f| subframe4_page(&f.words)).collect();
    println!("coldstart: subframe 4 pages {pages:?}");
    assert!(
        pages.len() >= 10 && pages.contains(&57),
        "the scan finds the stream's pages: {pages:?}"
    );
    assert!(
        !pages.contains(&56),
        "page 18 is in the stream after all: test it against the header"
    );
    let (outputs, stats) = decode_all(&frames, WordPolarity::WholeWordComplemented, COLDSTART_WEEK);
    let iono_utc = outputs.iter().filter(|o| matches!(o, LnavOutput::IonoUtc(..))).count();
    assert_eq!(
        (iono_utc, stats.iono_utc),
        (0, 0),
        "decoded a page 18 the stream does not hold"
    );
}

#[test]
fn x20p_decodes_without_parity_failures() {
    let frames = gps_frames(X20P_UBX);
    let prns: std::collections::BTreeSet<u8> = frames.iter().map(|f| f.prn).collect();
    // 2025-08-28 is GPS week 2381.
    let (outputs, stats) = decode_all(&frames, WordPolarity::WholeWordComplemented, 2381);
    let ephs = ephemerides(&outputs);
    println!("x20p: {} GPS frames from PRNs {prns:?}, {stats:?}", frames.len());
    assert_eq!(stats.parity_failures, 0);
    assert_eq!(stats.bad_preamble, 0);
    // L2C/L5 CNAV frames handed in by mistake are rejected, not decoded.
    let all = gps_frames_of(X20P_UBX, false);
    let (all_outputs, all_stats) = decode_all(&all, WordPolarity::WholeWordComplemented, 2381);
    println!("x20p: all GPS signals, {} frames, {all_stats:?}", all.len());
    assert_eq!(all_outputs, outputs);
    assert!(!ephs.is_empty());
    for e in &ephs {
        println!(
            "x20p: G{:02} week {} toe {} IODE {} sqrtA {:.6} e {:.6}",
            e.prn, e.week, e.toe_s, e.iode, e.sqrt_a_sqrtm, e.e
        );
        assert!((5153.0..=5154.0).contains(&e.sqrt_a_sqrtm), "G{:02} sqrtA", e.prn);
        assert!(e.e < 0.03, "G{:02} e", e.prn);
        assert_eq!(e.week, 2381, "G{:02} week", e.prn);
    }
}

#[test]
fn bit_flips_in_real_subframes_are_caught() {
    let frames = gps_frames(COLDSTART_UBX);
    let mut clean = LnavDecoder::new();
    let good: Vec<&Frame> = frames
        .iter()
        .filter(|f| clean.push(f.prn, &f.words, COLDSTART_WEEK).is_ok())
        .take(40)
        .collect();
    assert!(!good.is_empty());
    let mut decoder = LnavDecoder::new();
    for frame in good {
        for word in 0..10 {
            for bit in 0..30 {
                let mut words = frame.words.clone();
                words[word] ^= 1 << bit;
                let err = decoder.push(frame.prn, &words, COLDSTART_WEEK).unwrap_err();
                if word == 0 && bit >= 22 {
                    assert_eq!(err, LnavError::BadPreamble);
                } else {
                    assert!(matches!(err, LnavError::Parity { .. }), "{err:?}");
                }
            }
        }
    }
}

#[test]
fn random_words_never_panic() {
    // xorshift64*: deterministic, no extra dependency.
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 32) as u32
    };
    let mut decoder = LnavDecoder::new();
    for _ in 0..20_000 {
        let len = (next() % 12) as usize;
        let mut words: Vec<u32> = (0..len).map(|_| next()).collect();
        if let Some(w) = words.first_mut() {
            // Valid preamble half the time, so parity and field code run too.
            if next() & 1 == 0 {
                *w = (*w & !(0xFF << 22)) | (0x8B << 22);
            }
        }
        let prn = (next() % 40) as u8;
        let _ = decoder.push(prn, &words, next() % 5000);
    }
    assert!(decoder.stats().subframes == 20_000);
}
