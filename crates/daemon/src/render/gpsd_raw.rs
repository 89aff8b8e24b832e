//! gpsd's RAW class (gpsd_json(5)): the receiver's own measurements of an epoch,
//! every system and signal it tracked, as gpsd 3.22's u-blox driver reports an
//! RXM-RAWX, before that epoch's TPV and SKY. It is what `gpsrinex` turns into
//! a RINEX observation file.
//!
//! gpsd's conventions, kept so that its clients read ours alike:
//! - `time`/`nsec`: the receiver's time tag (RAWX rcvTow, GPS time) in UTC, as
//!   Unix seconds and nanoseconds: not corrected by the solved clock bias (it is
//!   the time the measurements were taken at, as the receiver says).
//! - `obs`: gpsd's RINEX-like name of the signal ("L" + band + attribute, e.g.
//!   GPS L1 C/A "L1C", Galileo E5b I "L7I", BeiDou B1I "L2I"); `sigid` (u-blox
//!   sigId) only when not 0, `freqid` (u-blox freqId) for GLONASS only.
//! - `pseudorange` only when the receiver marks it valid, `carrierphase` only
//!   when valid and its cpStdev index is at most 5 (as RTKLIB also takes it);
//!   `lli` 2 when the lock time is 0 (a possible slip), else 0.

use serde::Serialize;

use coastnav_core::gnss::time::GpsTime;
use coastnav_core::ingest::sfrbx::{GNSS_BEIDOU, GNSS_GALILEO, GNSS_GLONASS, GNSS_GPS, GNSS_QZSS, GNSS_SBAS};
use coastnav_core::obs::{ReceiverMeasurement, ReceiverMeasurements};
use coastnav_core::ubx::{TRK_CP_VALID, TRK_PR_VALID};

/// The largest cpStdev index whose carrier phase is reported.
const MAX_CP_STDEV_INDEX: u8 = 5;
/// SBAS svId 120-158 is RINEX S20-S58.
const SBAS_SVID_OFFSET: u8 = 100;
/// `lli` of a measurement whose lock time is 0.
const LLI_POSSIBLE_SLIP: u8 = 2;

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Raw {
    pub class: &'static str,
    pub device: String,
    pub time: i64,
    pub nsec: i64,
    pub rawdata: Vec<RawMeasurement>,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RawMeasurement {
    pub gnssid: u8,
    pub svid: u8,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigid: Option<u8>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub freqid: Option<u8>,
    pub snr: u8,
    pub obs: &'static str,
    pub lli: u8,
    pub locktime: u16,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pseudorange: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub carrierphase: Option<f64>,
    pub doppler: f64,
}

/// The RAW object of an epoch's measurements, with GPS - UTC `leap_s`.
pub fn raw(m: &ReceiverMeasurements, leap_s: i32, device: &str) -> Raw {
    let (time, nsec) = GpsTime::new(u32::from(m.week), m.rcv_tow_s).unix_utc(leap_s);
    Raw {
        class: "RAW",
        device: device.to_string(),
        time,
        nsec: i64::from(nsec),
        rawdata: m.meas.iter().map(measurement).collect(),
    }
}

fn measurement(m: &ReceiverMeasurement) -> RawMeasurement {
    let cp_ok = m.trk_stat & TRK_CP_VALID != 0 && m.cp_stdev_index <= MAX_CP_STDEV_INDEX;
    RawMeasurement {
        gnssid: m.gnss_id,
        svid: match m.gnss_id {
            GNSS_SBAS => m.sv_id.saturating_sub(SBAS_SVID_OFFSET),
            _ => m.sv_id,
        },
        sigid: (m.sig_id != 0).then_some(m.sig_id),
        freqid: (m.gnss_id == GNSS_GLONASS).then_some(m.freq_id),
        snr: m.cno_dbhz,
        obs: obs_code(m.gnss_id, m.sig_id),
        lli: if m.lock_time_ms == 0 { LLI_POSSIBLE_SLIP } else { 0 },
        locktime: m.lock_time_ms,
        pseudorange: (m.trk_stat & TRK_PR_VALID != 0 && m.pseudorange_m.is_finite()).then_some(m.pseudorange_m),
        carrierphase: (cp_ok && m.carrier_cycles.is_finite()).then_some(m.carrier_cycles),
        doppler: m.doppler_hz,
    }
}

/// gpsd's name of a u-blox (gnssId, sigId): unknown sigIds take the system's
/// first signal, as gpsd's driver does.
fn obs_code(gnss_id: u8, sig_id: u8) -> &'static str {
    match (gnss_id, sig_id) {
        // GPS: L1 C/A, L2 CL, L2 CM
        (GNSS_GPS, 3) => "L2C",
        (GNSS_GPS, 4) => "L2X",
        (GNSS_GPS | GNSS_SBAS, _) => "L1C",
        // Galileo: E1 C, E1 B, E5b I, E5b Q
        (GNSS_GALILEO, 1) => "L1B",
        (GNSS_GALILEO, 5) => "L7I",
        (GNSS_GALILEO, 6) => "L7Q",
        (GNSS_GALILEO, _) => "L1C",
        // BeiDou: B1I D1, B1I D2, B2I D1, B2I D2
        (GNSS_BEIDOU, 1) => "L2I",
        (GNSS_BEIDOU, 2) => "L7Q",
        (GNSS_BEIDOU, 3) => "L7I",
        (GNSS_BEIDOU, _) => "L2Q",
        // QZSS: L1 C/A, L2 CM, L2 CL
        (GNSS_QZSS, 4) => "L2S",
        (GNSS_QZSS, 5) => "L2L",
        (GNSS_QZSS, _) => "L1C",
        // GLONASS: L1 OF, L2 OF
        (GNSS_GLONASS, 2) => "L2C",
        (GNSS_GLONASS, _) => "L1C",
        // IMES and anything else
        _ => "",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meas(gnss_id: u8, sv_id: u8, sig_id: u8) -> ReceiverMeasurement {
        ReceiverMeasurement {
            gnss_id,
            sv_id,
            sig_id,
            freq_id: 9,
            pseudorange_m: 21_664_009.058107,
            carrier_cycles: 113_845_137.954649,
            doppler_hz: -1642.5376,
            lock_time_ms: 10_000,
            cno_dbhz: 45,
            cp_stdev_index: 2,
            trk_stat: TRK_PR_VALID | TRK_CP_VALID,
        }
    }

    #[test]
    fn time_is_the_receiver_tag_in_utc() {
        // GPS week 2363, tow 455_895.996 with 18 leap seconds: 2025-04-25 06:37:57.996 UTC
        let m = ReceiverMeasurements {
            week: 2363,
            rcv_tow_s: 455_895.996,
            meas: vec![],
        };
        let r = raw(&m, 18, "/dev/ttyACM0");
        assert_eq!(r.time, 1_745_563_077);
        assert_eq!(r.nsec, 996_000_000);
        assert_eq!(
            crate::render::gpsd::to_line(&r),
            "{\"class\":\"RAW\",\"device\":\"/dev/ttyACM0\",\"time\":1745563077,\"nsec\":996000000,\"rawdata\":[]}\r\n"
        );
    }

    #[test]
    fn measurements_as_gpsd_names_and_filters_them() {
        let r = raw(
            &ReceiverMeasurements {
                week: 2363,
                rcv_tow_s: 1.0,
                meas: vec![
                    meas(0, 32, 0),
                    meas(2, 18, 5),
                    meas(3, 7, 0),
                    meas(GNSS_GLONASS, 3, 2),
                    meas(GNSS_SBAS, 131, 0),
                ],
            },
            18,
            "d",
        );
        let got: Vec<_> = r
            .rawdata
            .iter()
            .map(|m| (m.gnssid, m.svid, m.sigid, m.freqid, m.obs))
            .collect();
        assert_eq!(
            got,
            [
                (0, 32, None, None, "L1C"),
                (2, 18, Some(5), None, "L7I"),
                (3, 7, None, None, "L2Q"),
                (GNSS_GLONASS, 3, Some(2), Some(9), "L2C"),
                (GNSS_SBAS, 31, None, None, "L1C"),
            ]
        );
        let g = &r.rawdata[0];
        assert_eq!((g.snr, g.lli, g.locktime), (45, 0, 10_000));
        assert_eq!(g.pseudorange, Some(21_664_009.058107));
        assert_eq!(g.carrierphase, Some(113_845_137.954649));
        // an invalid pseudorange, a noisy or invalid carrier, a lost lock
        let mut bad = meas(0, 5, 0);
        bad.trk_stat = TRK_CP_VALID;
        bad.cp_stdev_index = 6;
        bad.lock_time_ms = 0;
        let b = measurement(&bad);
        assert_eq!((b.pseudorange, b.carrierphase, b.lli), (None, None, LLI_POSSIBLE_SLIP));
        bad.cp_stdev_index = 5;
        assert!(measurement(&bad).carrierphase.is_some());
        bad.trk_stat = 0;
        assert_eq!(measurement(&bad).carrierphase, None);
    }
}
