//! RINEX navigation reader: GPS LNAV ephemerides of RINEX 2.x GPS nav files and RINEX 3.x
//! (mixed or GPS) nav files, plus the header's Klobuchar, GPS-UTC and leap-second records.
//!
//! Fields are cut by fixed columns, never by blanks: Fortran D19.12 fields touch when
//! negative (`-1.234567890123D-04-5.678D+00`). RINEX 2 records are 8 lines (first field
//! 22 characters, then 3X,4D19.12); RINEX 3 records start with the satellite id in column 1
//! (23 characters, then 4X,4D19.12), and non-GPS records are skipped by that: every line
//! up to the next one with a non-blank column 1 belongs to the record (GLONASS and SBAS have
//! 4 lines, Galileo, BeiDou, QZSS and NavIC 8).
//!
//! Galileo (`E`), BeiDou (`C`), QZSS (`J`) and GLONASS (`R`) records of RINEX 3 files are
//! read too, into [`NavData::galileo`], [`NavData::beidou`], [`NavData::qzss`] and
//! [`NavData::glonass`], with the header's `GAL` NeQuick and
//! `BDSA`/`BDSB` Klobuchar coefficients and `GAUT` / `GAGP` (`GPGA`) time offsets; the
//! GPS results and counts are the same with or without them. Every Keplerian record's
//! orbit lines are read once, into a [`Kepler`] (`record_kepler`).

use std::io::BufRead;
use std::path::Path;

use nalgebra::Vector3;

use super::{
    field, header_label, parse_calendar, parse_int, parse_real, read_version_line, trim, RinexError, TextLines,
};
use crate::gnss::beidou::{BdsEphemeris, BDT_GPS_WEEK_OFFSET, MAX_BDS_PRN};
use crate::gnss::constants::QZSS_PRN_BASE;
use crate::gnss::corrections::{KlobucharParams, UtcParams};
use crate::gnss::ephemeris::{GpsEphemeris, NavStore, OutOfRange};
use crate::gnss::galileo::{GalEphemeris, GalHealth, GalNavSource, GstOffset, NequickCoeffs};
use crate::gnss::glonass::{GloEphemeris, MAX_GLO_SLOT};
use crate::gnss::kepler::Kepler;
use crate::gnss::leap::leap_seconds_at;
use crate::gnss::lnav::{fit_interval_h, resolve_week_8bit, ura_index_to_m};
use crate::gnss::time::{resolve_week_10bit, GpsTime};

/// Everything a nav file gives for GPS.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NavData {
    /// GPS ephemerides in file order.
    pub ephemerides: Vec<GpsEphemeris>,
    /// ION ALPHA + ION BETA (RINEX 2) or IONOSPHERIC CORR GPSA + GPSB (RINEX 3), when both
    /// halves are present.
    pub iono: Option<KlobucharParams>,
    /// DELTA-UTC: A0,A1,T,W (RINEX 2) or TIME SYSTEM CORR GPUT (RINEX 3), when the header
    /// also has LEAP SECONDS (UTC needs both).
    pub utc: Option<UtcParams>,
    pub leap_s: Option<i32>,
    pub skipped: NavSkipCounts,
    /// Galileo ephemerides (I/NAV and F/NAV) in file order (RINEX 3).
    pub galileo: Vec<GalEphemeris>,
    /// IONOSPHERIC CORR GAL: NeQuick-G ai0-ai2.
    pub galileo_iono: Option<NequickCoeffs>,
    /// TIME SYSTEM CORR GAUT: GST - UTC.
    pub gst_utc: Option<GstOffset>,
    /// TIME SYSTEM CORR GAGP (3.02+) or GPGA (3.00-3.01): GST - GPS, the GGTO.
    pub gst_gps: Option<GstOffset>,
    /// Galileo records left out: malformed, PRN outside 1-36 or a value out of range.
    pub galileo_skipped: usize,
    /// BeiDou ephemerides (D1 and D2) in file order (RINEX 3 `C` records).
    pub beidou: Vec<BdsEphemeris>,
    /// BeiDou records left out: malformed, PRN outside 1-63 or a value out of range.
    pub beidou_skipped: usize,
    /// IONOSPHERIC CORR BDSA + BDSB: BeiDou's Klobuchar coefficients.
    pub beidou_iono: Option<KlobucharParams>,
    /// QZSS LNAV ephemerides (RINEX 3 `J` records), PRN 193-202, apart from GPS's.
    pub qzss: Vec<GpsEphemeris>,
    /// QZSS records left out: malformed, PRN outside J01-J10 or a value out of range.
    pub qzss_skipped: usize,
    /// GLONASS sets (RINEX 3 `R` records), t_b in GPS time.
    pub glonass: Vec<GloEphemeris>,
    /// GLONASS records left out: malformed, slot outside R01-R27 or a value out of range.
    pub glonass_skipped: usize,
}

/// Records the reader left out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NavSkipCounts {
    /// Records of other systems (RINEX 3).
    pub non_gps_records: usize,
    /// GPS records with a PRN outside 1-32.
    pub prn_out_of_range: usize,
    /// GPS records with a field that does not parse or a missing line.
    pub malformed_records: usize,
    /// Lines outside any record.
    pub skipped_lines: usize,
    /// GPS records with a time, clock term or orbit element outside its IS-GPS-200 range
    /// ([`GpsEphemeris::check_ranges`]).
    pub out_of_range: usize,
    /// Header Klobuchar (GPSA/GPSB, BDSA/BDSB) or GPS-UTC parameters outside their
    /// IS-GPS-200 / BDS ICD range (left out).
    pub header_out_of_range: usize,
}

/// Read a nav file (plain, gzip).
pub fn read_nav(path: &Path) -> Result<NavData, RinexError> {
    let name = path.display().to_string();
    parse_text(super::open_text(path)?, &name)
}

impl NavData {
    /// Into `nav`: every ephemeris, and the header's ionospheres and UTC where `nav`
    /// has none yet (the first file's win).
    pub fn load_into(self, nav: &mut NavStore) {
        for e in self.ephemerides {
            nav.insert(e);
        }
        for e in self.galileo {
            nav.galileo.insert(e);
        }
        for e in self.beidou {
            nav.beidou.insert(e);
        }
        for e in self.qzss {
            nav.qzss.insert(e);
        }
        for e in self.glonass {
            nav.glonass.insert(e);
        }
        nav.iono = nav.iono.or(self.iono);
        nav.bds_iono = nav.bds_iono.or(self.beidou_iono);
        nav.utc = nav.utc.or(self.utc);
    }
}

/// Read nav data from any byte stream (plain or gzip); `name` labels error messages.
pub fn parse_nav(r: Box<dyn BufRead>, name: &str) -> Result<NavData, RinexError> {
    parse_text(super::decode_text(r, name)?, name)
}

/// Lines per GPS (Galileo, BeiDou, QZSS) record.
const GPS_RECORD_LINES: usize = 8;
/// Width of a D19.12 field.
const W: usize = 19;

/// Format version differences: where fields start.
#[derive(Debug, Clone, Copy)]
struct Layout {
    v3: bool,
    /// Blank columns before the first field of a continuation line (3 or 4).
    indent: usize,
}

impl Layout {
    /// Start column of field `k` (0-3) of a record line. On the first line, field 0 is the
    /// SV/epoch field (22 or 23 characters = indent + 19), so the same formula holds.
    fn col(&self, k: usize) -> usize {
        self.indent + W * k
    }
}

/// The header records that feed [`NavData`].
#[derive(Debug, Default)]
struct NavHeader {
    alpha: Option<[f64; 4]>,
    beta: Option<[f64; 4]>,
    /// a0 (s), a1 (s/s), tot (s), week of tot.
    utc_poly: Option<(f64, f64, f64, u32)>,
    leap: Option<LeapRecord>,
    gal_iono: Option<[f64; 3]>,
    bds_alpha: Option<[f64; 4]>,
    bds_beta: Option<[f64; 4]>,
    gaut: Option<GstOffset>,
    gagp: Option<GstOffset>,
}

/// LEAP SECONDS: current and (RINEX 3.01+) scheduled values.
#[derive(Debug, Clone, Copy)]
struct LeapRecord {
    dt_ls_s: i32,
    dt_lsf_s: Option<i32>,
    wn_lsf: Option<u32>,
    dn: Option<u8>,
}

fn parse_text(text: Box<dyn BufRead>, name: &str) -> Result<NavData, RinexError> {
    let mut lines = TextLines::new(text, name);
    let layout = read_version(&mut lines)?;
    let header = read_header(&mut lines, layout)?;
    let mut data = NavData::default();
    read_records(&mut lines, layout, &mut data)?;
    data.leap_s = header.leap.map(|l| l.dt_ls_s);
    data.galileo_iono = header.gal_iono.map(|ai| NequickCoeffs { ai });
    data.gst_utc = header.gaut;
    data.beidou_iono = header
        .bds_alpha
        .zip(header.bds_beta)
        .map(|(alpha, beta)| KlobucharParams { alpha, beta });
    data.gst_gps = header.gagp;
    data.iono = header
        .alpha
        .zip(header.beta)
        .map(|(alpha, beta)| KlobucharParams { alpha, beta });
    data.utc = utc_params(&header, &data.ephemerides);
    if data.iono.is_some_and(|k| !k.in_icd_range()) {
        data.iono = None;
        data.skipped.header_out_of_range += 1;
    }
    if data.beidou_iono.is_some_and(|k| !k.in_icd_range()) {
        tracing::warn!("{name}: BDSA/BDSB outside what D1 can broadcast, not used");
        data.beidou_iono = None;
        data.skipped.header_out_of_range += 1;
    }
    if data.utc.is_some_and(|u| !u.in_icd_range()) {
        data.utc = None;
        data.skipped.header_out_of_range += 1;
    }
    Ok(data)
}

fn read_version(lines: &mut TextLines) -> Result<Layout, RinexError> {
    let v = read_version_line(lines, "navigation")?;
    let name = lines.name.clone();
    let major = v.version.floor() as u32;
    // RINEX 2 'N' is GPS nav ('G' GLONASS, 'H' SBAS); RINEX 3 'N' is any GNSS nav.
    if v.file_type != b'N' {
        let reason = format!(
            "file type {:?} in column 21 (want 'N': GPS / GNSS navigation)",
            char::from(v.file_type)
        );
        return Err(RinexError::NotRinex {
            file: name,
            line: 1,
            expected: "navigation",
            reason,
        });
    }
    match major {
        2 => Ok(Layout { v3: false, indent: 3 }),
        3 => Ok(Layout { v3: true, indent: 4 }),
        _ => Err(RinexError::UnsupportedVersion {
            file: name,
            line: 1,
            version: v.version,
            supported: "2.x, 3.x",
        }),
    }
}

fn read_header(lines: &mut TextLines, layout: Layout) -> Result<NavHeader, RinexError> {
    let mut h = NavHeader::default();
    loop {
        let Some(line) = lines.next_line()? else {
            return Err(RinexError::TruncatedHeader {
                file: lines.name.clone(),
            });
        };
        if header_label(line) == b"END OF HEADER" {
            return Ok(h);
        }
        if let Err(reason) = apply_header_line(&mut h, line, layout) {
            let label = String::from_utf8_lossy(header_label(line)).into_owned();
            return Err(RinexError::Header {
                file: lines.name.clone(),
                line: lines.line_no(),
                label,
                reason,
            });
        }
    }
}

fn reals<const N: usize>(line: &[u8], start: usize, width: usize) -> Result<[f64; N], String> {
    let mut out = [0.0; N];
    for (k, v) in out.iter_mut().enumerate() {
        *v = parse_real(field(line, start + k * width, width))
            .map_err(|e| e.to_string())?
            .unwrap_or(0.0);
    }
    Ok(out)
}

fn int_field(line: &[u8], start: usize, width: usize) -> Result<Option<i64>, String> {
    parse_int(field(line, start, width)).map_err(|e| e.to_string())
}

fn apply_header_line(h: &mut NavHeader, line: &[u8], layout: Layout) -> Result<(), String> {
    let label = header_label(line);
    match label {
        // RINEX 2: 2X,4D12.4
        b"ION ALPHA" if !layout.v3 => h.alpha = Some(reals(line, 2, 12)?),
        b"ION BETA" if !layout.v3 => h.beta = Some(reals(line, 2, 12)?),
        // RINEX 3: A4,1X,4D12.4
        b"IONOSPHERIC CORR" => match field(line, 0, 4) {
            b"GPSA" => h.alpha = Some(reals(line, 5, 12)?),
            b"GPSB" => h.beta = Some(reals(line, 5, 12)?),
            b"GAL " => h.gal_iono = Some(reals(line, 5, 12)?),
            b"BDSA" => h.bds_alpha = Some(reals(line, 5, 12)?),
            b"BDSB" => h.bds_beta = Some(reals(line, 5, 12)?),
            _ => {}
        },
        b"TIME SYSTEM CORR" if field(line, 0, 4) == b"GAUT" => h.gaut = Some(time_corr(line)?),
        b"TIME SYSTEM CORR" if matches!(field(line, 0, 4), b"GAGP" | b"GPGA") => h.gagp = Some(time_corr(line)?),
        // RINEX 2: 3X,2D19.12,2I9
        b"DELTA-UTC: A0,A1,T,W" => {
            let [a0, a1] = reals(line, 3, 19)?;
            h.utc_poly = Some((
                a0,
                a1,
                int_or_zero(line, 41, 9)? as f64,
                week(int_or_zero(line, 50, 9)?)?,
            ));
        }
        // RINEX 3: A4,1X,D17.10,D16.9,I7,I5
        b"TIME SYSTEM CORR" if field(line, 0, 4) == b"GPUT" => {
            let a0 = parse_real(field(line, 5, 17))
                .map_err(|e| e.to_string())?
                .unwrap_or(0.0);
            let a1 = parse_real(field(line, 22, 16))
                .map_err(|e| e.to_string())?
                .unwrap_or(0.0);
            h.utc_poly = Some((
                a0,
                a1,
                int_or_zero(line, 38, 7)? as f64,
                week(int_or_zero(line, 45, 5)?)?,
            ));
        }
        // 4I6: current, future/past, week and day of the change (the last three since 3.01).
        b"LEAP SECONDS" => {
            let small = |v: Option<i64>| {
                v.map(i32::try_from)
                    .transpose()
                    .map_err(|_| "leap field out of range".to_string())
            };
            let dt_ls_s = small(int_field(line, 0, 6)?)?.ok_or("blank leap seconds")?;
            let dt_lsf_s = small(int_field(line, 6, 6)?)?;
            let wn_lsf = int_field(line, 12, 6)?.map(week).transpose()?;
            let dn = int_field(line, 18, 6)?
                .map(|d| u8::try_from(d).map_err(|_| "bad day number".to_string()))
                .transpose()?;
            h.leap = Some(LeapRecord {
                dt_ls_s,
                dt_lsf_s,
                wn_lsf,
                dn,
            });
        }
        _ => {}
    }
    Ok(())
}

/// A TIME SYSTEM CORR record: A4,1X,D17.10,D16.9,I7,I5 (a0, a1, reference time, week).
fn time_corr(line: &[u8]) -> Result<GstOffset, String> {
    let real = |start, width| {
        parse_real(field(line, start, width))
            .map_err(|e| e.to_string())
            .map(|v| v.unwrap_or(0.0))
    };
    Ok(GstOffset {
        a0_s: real(5, 17)?,
        a1_s_per_s: real(22, 16)?,
        t_ref_s: int_or_zero(line, 38, 7)? as f64,
        week: week(int_or_zero(line, 45, 5)?)?,
    })
}

fn int_or_zero(line: &[u8], start: usize, width: usize) -> Result<i64, String> {
    Ok(int_field(line, start, width)?.unwrap_or(0))
}

fn week(w: i64) -> Result<u32, String> {
    u32::try_from(w).map_err(|_| format!("bad week number {w}"))
}

/// UTC parameters when both the polynomial and the leap seconds are known. A week of tot
/// that is far from the ephemerides' weeks is taken as the 8-bit broadcast WNt (some
/// writers resolved it against the wrong 1024-week era).
fn utc_params(h: &NavHeader, ephs: &[GpsEphemeris]) -> Option<UtcParams> {
    let (a0_s, a1_s_per_s, tot_s, mut wnt) = h.utc_poly?;
    let leap = h.leap?;
    if let Some(ref_week) = ephs.first().map(|e| e.week) {
        if wnt.abs_diff(ref_week) > 128 {
            wnt = resolve_week_8bit(wnt % 256, ref_week);
        }
    }
    Some(UtcParams {
        a0_s,
        a1_s_per_s,
        tot_s,
        wnt,
        dt_ls_s: leap.dt_ls_s,
        // Unknown schedule: no change pending (dt_lsf = dt_ls).
        wn_lsf: leap.wn_lsf.unwrap_or(wnt),
        dn: leap.dn.unwrap_or(0),
        dt_lsf_s: leap.dt_lsf_s.unwrap_or(leap.dt_ls_s),
    })
}

/// Numbers of one GPS record: `values[n][k]` is field k of line n (line 0: the epoch is
/// field 0 and holds nothing here).
type RecordValues = [[Option<f64>; 4]; GPS_RECORD_LINES];

fn read_records(lines: &mut TextLines, layout: Layout, data: &mut NavData) -> Result<(), RinexError> {
    loop {
        let Some(line) = lines.next_line()? else {
            return Ok(());
        };
        if trim(line).is_empty() {
            continue;
        }
        if !record_start(line, layout) {
            data.skipped.skipped_lines += 1;
            continue;
        }
        if layout.v3 && matches!(line.first(), Some(b'E' | b'C' | b'J' | b'R')) {
            data.skipped.non_gps_records += 1;
            let first = line.to_vec();
            read_other_system(lines, &first, layout, data)?;
            continue;
        }
        if layout.v3 && line.first() != Some(&b'G') {
            data.skipped.non_gps_records += 1;
            skip_continuation_lines(lines)?;
            continue;
        }
        let head = match parse_record_head(line, layout) {
            Ok(h) => h,
            Err(reason) => {
                malformed(lines, &mut data.skipped, &reason);
                skip_continuation_lines_if_v3(lines, layout)?;
                continue;
            }
        };
        let mut values: RecordValues = [[None; 4]; GPS_RECORD_LINES];
        let first_line = read_values(line, 0, layout, &mut values[0]);
        match read_body(lines, layout, &mut values, first_line, "GPS nav")? {
            Err(reason) => malformed(lines, &mut data.skipped, &reason),
            Ok(()) if !(1..=32).contains(&head.prn) => data.skipped.prn_out_of_range += 1,
            Ok(()) => match ephemeris(&head, &values) {
                Ok(e) => match e.check_ranges() {
                    Ok(()) => data.ephemerides.push(e),
                    Err(why) => {
                        data.skipped.out_of_range += 1;
                        tracing::warn!(file = %lines.name, line = lines.line_no(), prn = e.prn, "skipping RINEX nav record: {why}");
                    }
                },
                Err(reason) => malformed(lines, &mut data.skipped, &reason),
            },
        }
    }
}

/// A Galileo (`E`), BeiDou (`C`), QZSS (`J`) or GLONASS (`R`) record into its list,
/// or counted as skipped; the GPS counts are never touched.
fn read_other_system(
    lines: &mut TextLines,
    first: &[u8],
    layout: Layout,
    data: &mut NavData,
) -> Result<(), RinexError> {
    fn keep<T>(parsed: Result<T, String>, list: &mut Vec<T>, skipped: &mut usize) {
        match parsed {
            Ok(e) => list.push(e),
            Err(_) => *skipped += 1,
        }
    }
    match first.first() {
        Some(b'E') => keep(
            read_other(
                lines,
                first,
                layout,
                "Galileo nav",
                GPS_RECORD_LINES,
                galileo_ephemeris,
                GalEphemeris::check_ranges,
            )?,
            &mut data.galileo,
            &mut data.galileo_skipped,
        ),
        Some(b'C') => keep(
            read_other(
                lines,
                first,
                layout,
                "BeiDou nav",
                GPS_RECORD_LINES,
                beidou_ephemeris,
                BdsEphemeris::check_ranges,
            )?,
            &mut data.beidou,
            &mut data.beidou_skipped,
        ),
        Some(b'R') => keep(
            read_other(
                lines,
                first,
                layout,
                "GLONASS nav",
                GLO_RECORD_LINES,
                glonass_ephemeris,
                GloEphemeris::check_ranges,
            )?,
            &mut data.glonass,
            &mut data.glonass_skipped,
        ),
        _ => keep(
            read_other(
                lines,
                first,
                layout,
                "QZSS nav",
                GPS_RECORD_LINES,
                qzss_ephemeris,
                GpsEphemeris::check_ranges_qzss,
            )?,
            &mut data.qzss,
            &mut data.qzss_skipped,
        ),
    }
    Ok(())
}

/// Lines of a GLONASS record: 4 (RINEX 3.00-3.04); 3.05 adds a fifth (status flags,
/// L1/L2 group delay, URAI, health flags), skipped as a continuation line.
const GLO_RECORD_LINES: usize = 4;

/// A GLONASS set (RINEX 3.05 Table A10): line 0 -tau_n, +gamma_n, the message frame
/// time; lines 1-3 X, Y, Z (km), their rates (km/s) and lunisolar accelerations
/// (km/s^2), with the health (0 = OK), the frequency channel and the age of the
/// data. The epoch is t_b in UTC.
fn glonass_ephemeris(head: &RecordHead, r: &Rec<'_>) -> Result<GloEphemeris, String> {
    if !(1..=i64::from(MAX_GLO_SLOT)).contains(&head.prn) {
        return Err(format!("GLONASS R{:02} outside R01-R{MAX_GLO_SLOT}", head.prn));
    }
    // the epoch line was read as GPS time: it is UTC, GPS - UTC seconds behind
    let toe = head.toc.add_s(f64::from(leap_seconds_at(&head.toc)));
    let km = |k: usize| -> Result<Vector3<f64>, String> {
        Ok(Vector3::new(r.need(1, k, "X")?, r.need(2, k, "Y")?, r.need(3, k, "Z")?) * 1e3)
    };
    Ok(GloEphemeris {
        slot: head.prn as u8,
        // saturating: a channel beyond i8 fails the range check as any other would
        channel: r.get(2, 3).round() as i8,
        toe,
        pos_m: km(0)?,
        vel_mps: km(1)?,
        acc_mps2: km(2)?,
        clock_bias_s: r.get(0, 1),
        rel_freq: r.get(0, 2),
        healthy: r.get(1, 3) == 0.0,
    })
}

/// A QZSS LNAV set (RINEX 3.04 Table A10: GPS's layout; `Jnn` is PRN 192 + nn, and line 7's
/// second field is the fit interval flag, 0 = 2 h, 1 = longer, IS-QZSS-PNT 4.1.2).
fn qzss_ephemeris(head: &RecordHead, r: &Rec<'_>) -> Result<GpsEphemeris, String> {
    if !(1..=10).contains(&head.prn) {
        return Err(format!("QZSS J{:02} outside J01-J10", head.prn));
    }
    let flag = r.whole(7, 1, 1.0, "fit interval flag")?;
    Ok(GpsEphemeris {
        prn: QZSS_PRN_BASE + head.prn as u8,
        fit_interval_h: if flag == 0 { 2.0 } else { 4.0 },
        ..ephemeris(head, r.0)?
    })
}

fn malformed(lines: &TextLines, skipped: &mut NavSkipCounts, reason: &str) {
    skipped.malformed_records += 1;
    tracing::warn!(file = %lines.name, line = lines.line_no(), "skipping malformed RINEX nav record: {reason}");
}

/// Whether a line opens a record: RINEX 3, a system letter in column 1; RINEX 2, a PRN
/// (I2) whose units digit in column 2 is never blank (continuation lines start with 3X).
fn record_start(line: &[u8], layout: Layout) -> bool {
    if layout.v3 {
        line.first().is_some_and(u8::is_ascii_uppercase)
    } else {
        line.get(1).is_some_and(u8::is_ascii_digit)
    }
}

/// Consume RINEX 3 continuation lines (blank column 1) of a record being skipped.
fn skip_continuation_lines(lines: &mut TextLines) -> Result<(), RinexError> {
    while let Some(line) = lines.next_line()? {
        if line.first() != Some(&b' ') {
            lines.unread();
            break;
        }
    }
    Ok(())
}

fn skip_continuation_lines_if_v3(lines: &mut TextLines, layout: Layout) -> Result<(), RinexError> {
    if layout.v3 {
        skip_continuation_lines(lines)?;
    }
    Ok(())
}

/// The first line of a GPS record: PRN and toc.
struct RecordHead {
    prn: i64,
    toc: GpsTime,
}

fn parse_record_head(line: &[u8], layout: Layout) -> Result<RecordHead, String> {
    let (prn_field, starts, widths) = if layout.v3 {
        // A1,I2.2,1X,I4,5(1X,I2.2)
        (field(line, 1, 2), [4, 9, 12, 15, 18, 21], [4, 2, 2, 2, 2, 2])
    } else {
        // I2,5I3,F5.1
        (field(line, 0, 2), [2, 5, 8, 11, 14, 17], [3, 3, 3, 3, 3, 5])
    };
    let prn = parse_int(prn_field)
        .map_err(|e| format!("PRN: {e}"))?
        .ok_or("blank PRN")?;
    let cal = parse_calendar(line, starts, widths)?;
    let toc = cal.to_gps_time().ok_or_else(|| format!("invalid toc {cal:?}"))?;
    Ok(RecordHead { prn, toc })
}

/// Parse the fields of record line `n` into `out`; Err names the first bad field.
fn read_values(line: &[u8], n: usize, layout: Layout, out: &mut [Option<f64>; 4]) -> Result<(), String> {
    let first = if n == 0 { 1 } else { 0 };
    for (k, slot) in out.iter_mut().enumerate().skip(first) {
        *slot = parse_real(field(line, layout.col(k), W)).map_err(|e| format!("line {n} field {k}: {e}"))?;
    }
    Ok(())
}

/// Read lines 1-7 of a GPS record. The outer Err is the end of the file inside the record;
/// the inner Err a malformed record (with the reader positioned after it).
fn read_body(
    lines: &mut TextLines,
    layout: Layout,
    values: &mut [[Option<f64>; 4]],
    first_line: Result<(), String>,
    label: &str,
) -> Result<Result<(), String>, RinexError> {
    let expected = values.len();
    let mut problem = first_line.err();
    for (n, slot) in values.iter_mut().enumerate().skip(1) {
        let Some(line) = lines.next_line()? else {
            return Err(RinexError::Truncated {
                file: lines.name.clone(),
                line: lines.line_no(),
                reason: format!("{label} record has {n} of {expected} lines"),
            });
        };
        let continuation = if layout.v3 {
            line.first() == Some(&b' ')
        } else {
            !record_start(line, layout)
        };
        if !continuation {
            lines.unread();
            return Ok(Err(format!("{label} record has only {n} lines")));
        }
        if let Err(reason) = read_values(line, n, layout, slot) {
            problem.get_or_insert(reason);
        }
    }
    Ok(problem.map_or(Ok(()), Err))
}

/// Build the ephemeris. toc_s counts from the start of toe's week (`week`), so when toc and
/// toe straddle a week boundary it lies just outside [0, 604800) and toc - toe stays exact,
/// as in the LNAV decoder.
fn ephemeris(head: &RecordHead, v: &RecordValues) -> Result<GpsEphemeris, String> {
    let r = Rec(v);
    let kepler = record_kepler(&r)?;
    let file_week = r.whole(5, 2, 100_000.0, "GPS week")?;
    // "Continuous" per the format, but some writers put the 10-bit broadcast week.
    let week = if file_week < 1024 && head.toc.week >= 1024 {
        resolve_week_10bit(file_week, head.toc.week)
    } else {
        file_week
    };
    let iodc = r.whole(6, 3, 1023.0, "IODC")? as u16;
    let fit = r.get(7, 1);
    let mut eph = GpsEphemeris {
        prn: head.prn as u8,
        week,
        toc_s: head.toc.diff_s(&GpsTime { week, tow_s: 0.0 }),
        af0_s: r.get(0, 1),
        af1_s_per_s: r.get(0, 2),
        af2_s_per_s2: r.get(0, 3),
        iode: r.whole(1, 0, 1023.0, "IODE")? as u16,
        ura_m: ura_upper_bound_m(r.get(6, 0)),
        health: r.whole(6, 1, 255.0, "SV health")? as u8,
        tgd_s: r.get(6, 2),
        iodc,
        // Hours; 0 or blank is "unknown" (4 h). Below 4 it can only be the LNAV fit flag,
        // which some writers put here.
        fit_interval_h: if fit <= 0.0 {
            4.0
        } else if fit < 4.0 {
            fit_interval_h(true, iodc)
        } else {
            fit
        },
        ..GpsEphemeris::default()
    };
    eph.set_kepler(&kepler);
    Ok(eph)
}

/// One record of another system (its first line read), built by `build` and checked by
/// `check`: Ok(Err(reason)) when it is left out (logged with the system's `label`).
#[allow(clippy::too_many_arguments)]
fn read_other<T>(
    lines: &mut TextLines,
    line: &[u8],
    layout: Layout,
    label: &str,
    record_lines: usize,
    build: impl Fn(&RecordHead, &Rec<'_>) -> Result<T, String>,
    check: impl Fn(&T) -> Result<(), OutOfRange>,
) -> Result<Result<T, String>, RinexError> {
    let parsed = match parse_record_head(line, layout) {
        Ok(head) => {
            let mut values: RecordValues = [[None; 4]; GPS_RECORD_LINES];
            let first_line = read_values(line, 0, layout, &mut values[0]);
            let body = read_body(lines, layout, &mut values[..record_lines], first_line, label)?;
            // later format versions' extra lines (GLONASS in 3.05)
            skip_continuation_lines(lines)?;
            body.and_then(|()| build(&head, &Rec(&values)))
                .and_then(|e| check(&e).map(|()| e).map_err(|e| e.to_string()))
        }
        Err(reason) => {
            skip_continuation_lines(lines)?;
            Err(reason)
        }
    };
    if let Err(reason) = &parsed {
        tracing::warn!(file = %lines.name, line = lines.line_no(), "skipping {label} record: {reason}");
    }
    Ok(parsed)
}

/// RINEX 3 data-source bits (Table A8): 0 I/NAV E1-B, 1 F/NAV E5a-I, 2 I/NAV E5b-I.
const GAL_SOURCE_FNAV: u32 = 1 << 1;

/// Build a Galileo set. Same orbit lines as GPS; line 5 holds the data sources and the
/// GAL week (= GPS week), line 6 SISA, health and the two BGDs.
fn galileo_ephemeris(head: &RecordHead, r: &Rec<'_>) -> Result<GalEphemeris, String> {
    if !(1..=i64::from(crate::gnss::galileo::MAX_GAL_PRN)).contains(&head.prn) {
        return Err(format!("Galileo PRN {} outside 1-36", head.prn));
    }
    let week = r.whole(5, 2, 100_000.0, "GAL week")?;
    let sources = r.whole(5, 1, 1023.0, "data sources")?;
    let sisa = r.get(6, 0);
    Ok(GalEphemeris {
        prn: head.prn as u8,
        source: if sources & GAL_SOURCE_FNAV != 0 {
            GalNavSource::Fnav
        } else {
            GalNavSource::Inav
        },
        week,
        toc_s: head.toc.diff_s(&GpsTime { week, tow_s: 0.0 }),
        af0_s: r.get(0, 1),
        af1_s_per_s: r.get(0, 2),
        af2_s_per_s2: r.get(0, 3),
        iod_nav: r.whole(1, 0, 1023.0, "IODnav")? as u16,
        // negative: no accuracy prediction available (NAPA)
        sisa_m: if sisa < 0.0 { f64::INFINITY } else { sisa },
        health: GalHealth::from_rinex_bits(r.whole(6, 1, 511.0, "SV health")? as u16),
        bgd_e1e5a_s: r.get(6, 2),
        bgd_e1e5b_s: r.get(6, 3),
        kepler: record_kepler(r)?,
    })
}

/// Build a BeiDou set (RINEX 3.04 Table A14): the orbit lines as GPS, the epoch (toc)
/// and toe in BDT, line 1 field 0 AODE, line 5 the BDT week, line 6 SV accuracy (m),
/// SatH1, TGD1, TGD2, line 7 field 1 AODC.
fn beidou_ephemeris(head: &RecordHead, r: &Rec<'_>) -> Result<BdsEphemeris, String> {
    if !(1..=i64::from(MAX_BDS_PRN)).contains(&head.prn) {
        return Err(format!("BeiDou PRN {} outside 1-{MAX_BDS_PRN}", head.prn));
    }
    let week_bdt = r.whole(5, 2, 8191.0, "BDT week")?;
    // the epoch is a BDT calendar date: read as GPS time it is the BDT week + 1356
    let toc_s = head.toc.diff_s(&GpsTime::new(week_bdt + BDT_GPS_WEEK_OFFSET, 0.0));
    Ok(BdsEphemeris {
        prn: head.prn as u8,
        week_bdt,
        toc_s,
        af0_s: r.get(0, 1),
        af1_s_per_s: r.get(0, 2),
        af2_s_per_s2: r.get(0, 3),
        aode: r.whole(1, 0, 1023.0, "AODE")? as u16,
        aodc: r.whole(7, 1, 1023.0, "AODC")? as u16,
        // the URA upper bound of the index, as for GPS: D1/D2 broadcast the GPS index
        ura_m: ura_upper_bound_m(r.get(6, 0)),
        sat_h1: r.whole(6, 1, 1.0, "SatH1")? as u8,
        tgd1_s: r.get(6, 2),
        tgd2_s: r.get(6, 3),
        kepler: record_kepler(r)?,
    })
}

/// The orbit lines every Keplerian record shares (RINEX 3.04 Tables A6, A8, A14): toe
/// and the 15 elements.
fn record_kepler(r: &Rec<'_>) -> Result<Kepler, String> {
    Ok(Kepler {
        toe_s: r.need(3, 0, "toe")?,
        crs_m: r.get(1, 1),
        delta_n_radps: r.get(1, 2),
        m0_rad: r.get(1, 3),
        cuc_rad: r.get(2, 0),
        e: r.get(2, 1),
        cus_rad: r.get(2, 2),
        sqrt_a_sqrtm: r.need(2, 3, "sqrt(A)")?,
        cic_rad: r.get(3, 1),
        omega0_rad: r.get(3, 2),
        cis_rad: r.get(3, 3),
        i0_rad: r.get(4, 0),
        crc_m: r.get(4, 1),
        omega_rad: r.get(4, 2),
        omega_dot_radps: r.get(4, 3),
        idot_radps: r.get(5, 0),
    })
}

/// The numbers of one record, by (line, field).
struct Rec<'a>(&'a RecordValues);

impl Rec<'_> {
    /// A field, 0 when blank.
    fn get(&self, n: usize, k: usize) -> f64 {
        self.0[n][k].unwrap_or(0.0)
    }

    fn need(&self, n: usize, k: usize, what: &str) -> Result<f64, String> {
        self.0[n][k].ok_or_else(|| format!("blank {what}"))
    }

    /// A whole number in 0..=max (blank: 0).
    fn whole(&self, n: usize, k: usize, max: f64, what: &str) -> Result<u32, String> {
        whole(self.get(n, k), max, what).map(|v| v as u32)
    }
}

fn whole(x: f64, max: f64, what: &str) -> Result<f64, String> {
    let r = x.round();
    if (0.0..=max).contains(&r) {
        Ok(r)
    } else {
        Err(format!("{what} {x} out of range"))
    }
}

/// The URA upper bound (IS-GPS-200 Table 20-I) of the smallest index whose bound covers the
/// stated accuracy, as RTKLIB reads it. This keeps RINEX and LNAV-decoded ephemerides
/// weighted alike, and makes sense of writers that put the URA index (0, 1, 2) in this
/// metres field: a URA below 2.4 m does not exist.
fn ura_upper_bound_m(accuracy_m: f64) -> f64 {
    (0u8..15)
        .map(ura_index_to_m)
        .find(|&bound| bound >= accuracy_m)
        .unwrap_or(f64::INFINITY)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn parse(text: &str) -> Result<NavData, RinexError> {
        parse_nav(Box::new(Cursor::new(text.as_bytes().to_vec())), "mem")
    }

    const V2: &str = "     2.11           N: GPS NAV DATA                         RINEX VERSION / TYPE
    0.7451D-08 -0.1490D-07 -0.5960D-07  0.1192D-06          ION ALPHA
    0.9011D+05 -0.6554D+05 -0.1311D+06  0.4588D+06          ION BETA
   -2.793967723850D-09-5.329070518200D-15    61440     2138 DELTA-UTC: A0,A1,T,W
    18                                                      LEAP SECONDS
                                                            END OF HEADER
 1 21  1  1  2  0  0.0 7.874774746600D-04-5.911715561520D-12 0.000000000000D+00
    5.200000000000D+01-7.362500000000D+01 4.318037039040D-09 2.893520298160D-02
   -3.784894943240D-06 1.022444642150D-02 1.076608896260D-06 5.153693731310D+03
    4.392000000000D+05-2.048909664150D-08-8.087355908090D-01 1.639127731320D-07
    9.827409334590D-01 3.673750000000D+02 8.219747770630D-01-8.439637433360D-09
   -3.007268045700D-10 1.000000000000D+00 2.138000000000D+03 0.000000000000D+00
    2.000000000000D+00 0.000000000000D+00 5.122274160390D-09 5.200000000000D+01
    4.329780000000D+05
";

    #[test]
    fn v2_record_and_header() {
        let d = parse(V2).unwrap();
        assert_eq!(d.ephemerides.len(), 1);
        let e = &d.ephemerides[0];
        assert_eq!((e.prn, e.week, e.iode, e.iodc), (1, 2138, 52, 52));
        assert_eq!(e.toe_s, 439_200.0);
        assert_eq!(e.toc_s, 7200.0 + 5.0 * 86400.0);
        assert_eq!(e.af0_s, 7.874774746600e-04);
        assert_eq!(e.af1_s_per_s, -5.911715561520e-12);
        assert_eq!(e.crs_m, -7.362500000000e+01);
        assert_eq!(e.sqrt_a_sqrtm, 5.153693731310e+03);
        assert_eq!(e.omega_dot_radps, -8.439637433360e-09);
        assert_eq!(e.ura_m, 2.4, "2.0 m is within URA index 0");
        assert_eq!(e.tgd_s, 5.122274160390e-09);
        assert_eq!(e.fit_interval_h, 4.0);
        assert_eq!(
            d.iono.unwrap().alpha,
            [0.7451e-08, -0.1490e-07, -0.5960e-07, 0.1192e-06]
        );
        assert_eq!(d.iono.unwrap().beta[3], 0.4588e+06);
        let utc = d.utc.unwrap();
        assert_eq!(
            (utc.a0_s, utc.a1_s_per_s, utc.tot_s, utc.wnt, utc.dt_ls_s),
            (-2.793967723850e-09, -5.329070518200e-15, 61440.0, 2138, 18)
        );
        assert_eq!(d.leap_s, Some(18));
    }

    #[test]
    fn toc_before_the_week_of_toe_goes_negative() {
        // toc Saturday 2021-01-02 23:59:44 (week 2138), toe 0 and week 2139 in the record.
        let text = V2
            .replace(" 1 21  1  1  2  0  0.0", " 1 21  1  2 23 59 44.0")
            .replace("    4.392000000000D+05-2.0489", "    0.000000000000D+00-2.0489")
            .replace("2.138000000000D+03 0.0000", "2.139000000000D+03 0.0000");
        let d = parse(&text).unwrap();
        let e = &d.ephemerides[0];
        assert_eq!((e.week, e.toe_s, e.toc_s), (2139, 0.0, -16.0));
        assert_eq!(e.toc().diff_s(&e.toe()), -16.0);
    }

    #[test]
    fn values_outside_their_icd_range_skip_the_record() {
        for (from, to, field) in [
            ("4.392000000000D+05-2.0489", "1.000000000000D+99-2.0489", "toe"),
            (" 7.874774746600D-04-5.91", "-1.00000000000D+300-5.91", "af0"),
            ("1.022444642150D-02", "3.022444642150D-01", "e"),
            ("5.153693731310D+03", "0.000000000000D+00", "sqrt(A)"),
        ] {
            assert!(V2.contains(from), "{from}");
            let d = parse(&V2.replace(from, to)).unwrap();
            assert_eq!((d.ephemerides.len(), d.skipped.out_of_range), (0, 1), "{field}");
        }
        let d = parse(&V2.replace("-2.793967723850D-09", "-2.793967723850D+09")).unwrap();
        assert_eq!((d.utc, d.skipped.header_out_of_range), (None, 1));
    }

    #[test]
    fn ura_bounds() {
        assert_eq!(ura_upper_bound_m(0.0), 2.4);
        assert_eq!(ura_upper_bound_m(2.8), 3.4);
        assert_eq!(ura_upper_bound_m(4.85), 4.85);
        assert_eq!(ura_upper_bound_m(1e9), f64::INFINITY);
    }

    #[test]
    fn v2_bad_field_and_truncation() {
        let bad = V2.replace("5.153693731310D+03", "5.15369373x310D+03");
        let d = parse(&bad).unwrap();
        assert_eq!((d.ephemerides.len(), d.skipped.malformed_records), (0, 1));
        let cut = &V2[..V2.len() - 30];
        assert!(matches!(parse(cut), Err(RinexError::Truncated { .. })));
        assert!(matches!(parse(""), Err(RinexError::Empty { .. })));
        assert!(matches!(parse("not a nav file\n"), Err(RinexError::NotRinex { .. })));
    }

    /// ESBC00DNK 2020-06-25's first E01 record: F/NAV (data sources 258 = bit 1 F/NAV
    /// E5a-I + bit 8 clock for E5a/E1), so no E5b BGD.
    const GAL: &str = "     3.04           N: GNSS NAV DATA    M: Mixed            RINEX VERSION / TYPE
GAL    2.8250e+01  7.8125e-03  1.0071e-02  0.0000E+00       IONOSPHERIC CORR
GAUT -9.3132257462E-10 0.000000000E+00 345600 2111          TIME SYSTEM CORR
GPGA  2.3574102670E-09 3.996802889E-15 345600 2111          TIME SYSTEM CORR
                                                            END OF HEADER
E01 2020 06 24 23 30 00-8.846927667037e-04-7.972289495228e-12 0.000000000000e+00
     6.100000000000e+01 1.865625000000e+01 2.656539226950e-09-1.832282909549e+00
     8.568167686462e-07 9.650341235101e-05 1.049041748047e-05 5.440602037430e+03
     3.438000000000e+05 1.862645149231e-09 2.123282284601e-01-1.452863216400e-07
     9.828296477370e-01 1.298750000000e+02-2.778709093141e+00-5.216288707934e-09
    -6.996720012901e-10 2.580000000000e+02 2.111000000000e+03
     3.120000000000e+00 0.000000000000e+00-1.862645149231e-09 0.000000000000e+00
     3.445400000000e+05
";

    #[test]
    fn v3_galileo_records_beside_gps() {
        // an I/NAV copy: sources 517 = bits 0, 2 (E1-B, E5b-I) + 9 (clock for E5b/E1)
        let inav = GAL.replacen("2.580000000000e+02", "5.170000000000e+02", 1).replacen(
            "3.120000000000e+00 0.000000000000e+00",
            "-1.00000000000e+00 3.200000000000e+02",
            1,
        );
        let text = format!("{GAL}{}", inav.lines().skip(5).collect::<Vec<_>>().join("\n"));
        let d = parse(&text).unwrap();
        assert!(d.ephemerides.is_empty());
        assert_eq!((d.skipped.non_gps_records, d.skipped.malformed_records), (2, 0));
        assert_eq!(d.galileo.len(), 2);
        let e = &d.galileo[0];
        assert_eq!((e.prn, e.iod_nav, e.week, e.source), (1, 61, 2111, GalNavSource::Fnav));
        assert_eq!(
            (e.kepler.toe_s, e.toc_s, e.af0_s),
            (343_800.0, 343_800.0, -8.846927667037e-04)
        );
        assert_eq!(
            (e.kepler.sqrt_a_sqrtm, e.kepler.omega_dot_radps),
            (5.440602037430e+03, -5.216288707934e-09)
        );
        assert_eq!(
            (e.sisa_m, e.bgd_e1e5a_s, e.bgd_e1e5b_s),
            (3.12, -1.862645149231e-09, 0.0)
        );
        assert!(e.health.e1b.ok() && e.health.e5b.ok());
        let f = &d.galileo[1];
        assert_eq!(f.source, GalNavSource::Inav);
        assert_eq!(f.sisa_m, f64::INFINITY, "SISA -1: no accuracy prediction");
        assert_eq!(f.health.to_rinex_bits(), 320, "3.2e2: E5b DVS + E5b HS 2");
        assert_eq!(d.galileo_iono.unwrap().ai, [28.25, 7.8125e-03, 1.0071e-02]);
        assert_eq!(d.gst_utc.unwrap().a0_s, -9.3132257462e-10);
        let ggto = d.gst_gps.unwrap();
        assert_eq!(
            (ggto.a0_s, ggto.t_ref_s, ggto.week),
            (2.3574102670e-09, 345_600.0, 2111)
        );
    }

    #[test]
    fn v3_galileo_source_and_bad_records() {
        let inav = GAL.replacen("2.580000000000e+02", "5.170000000000e+02", 1);
        assert_eq!(parse(&inav).unwrap().galileo[0].source, GalNavSource::Inav);
        for (from, to) in [
            ("E01 2020", "E37 2020"),
            ("5.440602037430e+03", "5.44060203x430e+03"),
            ("5.440602037430e+03", "0.000000000000e+00"),
        ] {
            let d = parse(&GAL.replacen(from, to, 1)).unwrap();
            assert_eq!((d.galileo.len(), d.galileo_skipped), (0, 1), "{to}");
            assert_eq!(
                d.skipped.malformed_records + d.skipped.out_of_range,
                0,
                "GPS counts untouched"
            );
        }
    }

    /// ESBC00DNK 2020-06-25's first C05 record (GEO, Septentrio: broadcast AODE 1) and
    /// first J01 record (QZSS, fit flag 0).
    const BDS_QZSS: &str = "     3.04           N: GNSS NAV DATA    M: Mixed            RINEX VERSION / TYPE
BDSA   1.1176e-08  2.9802e-08 -4.1723e-07  5.9605E-07       IONOSPHERIC CORR
BDSB   1.2698e+05  0.0000e+00 -1.1796e+06  1.3107E+06       IONOSPHERIC CORR
                                                            END OF HEADER
C05 2020 06 24 22 00 00-5.154609680176e-04-6.708145150469e-11 0.000000000000e+00
     1.000000000000e+00-4.142968750000e+02-3.141559429989e-09-1.101749161212e+00
    -1.366203650832e-05 3.830116475001e-04-1.177610829473e-05 6.493378950119e+03
     3.384000000000e+05-6.146728992462e-08 2.697580724014e+00 6.146728992462e-08
     1.136268367853e-01 3.549843750000e+02-1.027125663175e+00 4.100527946305e-09
     3.321566928024e-10 0.000000000000e+00 7.550000000000e+02
     2.000000000000e+00 0.000000000000e+00 1.000000000000e-10-9.300000000000e-09
     3.384276000000e+05 0.000000000000e+00
J01 2020 06 25 11 00 00-2.819551154971e-04 5.684341886081e-12 0.000000000000e+00
     2.010000000000e+02-3.591562500000e+02 1.487561962927e-09 2.868171997688e+00
    -1.077167689800e-05 7.578011264559e-02 3.583729267120e-05 6.493466983795e+03
     3.852000000000e+05 1.190230250359e-06-2.201465120842e+00 1.600012183189e-06
     7.264422575902e-01-1.024000000000e+03-1.556061202938e+00-2.021155617816e-09
     1.379343169465e-09 2.000000000000e+00 2.111000000000e+03 1.000000000000e+00
     2.800000000000e+00 0.000000000000e+00-5.587935447693e-09 9.690000000000e+02
     3.837780000000e+05 0.000000000000e+00
";

    #[test]
    fn v3_beidou_and_qzss_records() {
        let d = parse(BDS_QZSS).unwrap();
        assert!(d.ephemerides.is_empty(), "no GPS record");
        assert_eq!((d.skipped.non_gps_records, d.beidou.len(), d.qzss.len()), (2, 1, 1));
        let c = &d.beidou[0];
        // BDT epoch 2020-06-24 22:00:00: BDT week 755, 338400 s (= GPST 22:00:14)
        assert_eq!(
            (c.prn, c.week_bdt, c.toc_s, c.kepler.toe_s),
            (5, 755, 338_400.0, 338_400.0)
        );
        assert_eq!(c.toe(), GpsTime::new(2111, 338_414.0));
        assert_eq!((c.aode, c.aodc, c.sat_h1, c.ura_m), (1, 0, 0, 2.4));
        assert_eq!((c.tgd1_s, c.tgd2_s), (1.0e-10, -9.3e-9));
        assert_eq!(
            (c.kepler.sqrt_a_sqrtm, c.kepler.i0_rad),
            (6.493378950119e+03, 1.136268367853e-01)
        );
        assert!(c.is_geo());
        let k = d.beidou_iono.unwrap();
        assert_eq!((k.alpha[0], k.beta[3]), (1.1176e-08, 1.3107e+06));
        assert_eq!(k.beta, [1.2698e+05, 0.0, -1.1796e+06, 1.3107e+06]);
        // a coefficient D1 cannot carry (beta3 > 127 x 2^16): left out and counted
        let bad = parse(&BDS_QZSS.replacen("1.3107E+06", "9.9999E+09", 1)).unwrap();
        assert_eq!((bad.beidou_iono, bad.skipped.header_out_of_range), (None, 1));
        assert_eq!(bad.beidou.len(), 1, "the records still read");
        let j = &d.qzss[0];
        assert_eq!(
            (j.prn, j.week, j.iode, j.iodc, j.toe_s),
            (193, 2111, 201, 969, 385_200.0)
        );
        assert_eq!((j.e, j.crc_m, j.fit_interval_h), (7.578011264559e-02, -1024.0, 2.0));
        assert_eq!(j.check_ranges_qzss(), Ok(()));
        assert_eq!(j.check_ranges().unwrap_err().field, "e", "beyond GPS's effective range");
    }

    #[test]
    fn v3_bad_beidou_and_qzss_records_are_skipped_and_named() {
        for (from, to) in [
            ("C05 2020", "C64 2020"),
            ("6.493378950119e+03", "6.49337895x119e+03"),
            ("6.493378950119e+03", "0.000000000000e+00"),
        ] {
            let d = parse(&BDS_QZSS.replacen(from, to, 1)).unwrap();
            assert_eq!((d.beidou.len(), d.beidou_skipped, d.qzss.len()), (0, 1, 1), "{to}");
            assert_eq!(
                d.skipped.malformed_records + d.skipped.out_of_range,
                0,
                "GPS counts untouched"
            );
        }
        let d = parse(&BDS_QZSS.replacen("J01 2020", "J11 2020", 1)).unwrap();
        assert_eq!((d.qzss.len(), d.qzss_skipped, d.beidou.len()), (0, 1, 1));
        // the file ends inside a BeiDou record: the error names the system
        let cut = &BDS_QZSS[..BDS_QZSS.find("J01").unwrap() - 90];
        let err = parse(cut).unwrap_err().to_string();
        assert!(err.ends_with("BeiDou nav record has 7 of 8 lines"), "{err}");
    }

    #[test]
    fn v3_glonass_records_of_four_and_five_lines() {
        // ESBC's R01 of 2020-06-25 00:15 UTC (3.05: a fifth line), the same as a
        // four-line record for R02, a slot outside R01-R27, then GPS still read
        let r01 = "R01 2020 06 25 00 15 00 6.356183439493e-05 0.000000000000e+00 3.456000000000e+05
     1.682726318359e+04 1.726848602295e+00 0.000000000000e+00 0.000000000000e+00
     5.647285644531e+03 1.820017814636e+00 9.313225746155e-10 1.000000000000e+00
     1.833408203125e+04-2.144553184509e+00-2.793967723846e-09 0.000000000000e+00
";
        let text = format!(
            "     3.05           N: GNSS NAV DATA    M: Mixed            RINEX VERSION / TYPE
                                                            END OF HEADER
{r01}                         .999999999999e+09 1.500000000000e+01
{}{}",
            r01.replacen("R01", "R02", 1),
            r01.replacen("R01", "R40", 1)
        );
        let d = parse(&text).unwrap();
        assert_eq!((d.glonass.len(), d.glonass_skipped), (2, 1));
        let e = &d.glonass[0];
        assert_eq!((e.slot, e.channel, e.healthy), (1, 1, true));
        // t_b: 00:15:00 UTC is 00:15:18 GPS (18 leap seconds), Thursday of week 2111
        assert_eq!(e.toe, GpsTime::new(2111, 4.0 * 86_400.0 + 15.0 * 60.0 + 18.0));
        assert_eq!(e.pos_m.x, 1.682726318359e+04 * 1e3);
        assert_eq!(e.vel_mps.z, -2.144553184509e+00 * 1e3);
        assert_eq!(e.acc_mps2.y, 9.313225746155e-10 * 1e3);
        assert_eq!(e.clock_bias_s, 6.356183439493e-05);
        assert_eq!(d.glonass[1].slot, 2);
        assert_eq!(d.skipped.non_gps_records, 3);
    }

    #[test]
    fn v3_skips_other_systems_by_record_start() {
        let text = "     3.04           N: GNSS NAV DATA    M: Mixed            RINEX VERSION / TYPE
GPSA    .2794D-07   .1490D-07  -.1788D-06  -.5960D-07       IONOSPHERIC CORR
GPSB    .1311D+06   .6554D+05  -.2621D+06   .2621D+06       IONOSPHERIC CORR
GPUT   .3725290298D-08  .532907052D-14  61440 2364          TIME SYSTEM CORR
                                                            END OF HEADER
R01 2025 04 25 06 45 00 -.1234D-04 0.0 0.0
     1.0 2.0 3.0 4.0
     1.0 2.0 3.0 4.0
     1.0 2.0 3.0 4.0
G25 2025 04 25 08 00 00  .489457976073D-03 -.113686837722D-11  .000000000000D+00
      .730000000000D+02  .102875000000D+03  .492199073496D-08  .121826291176D+01
      .531040132046D-05  .122986361384D-01  .974535942078D-05  .515364361000D+04
      .460800000000D+06 -.210478901863D-06  .298942350206D+00  .223517417908D-07
      .949063522065D+00  .186875000000D+03  .112541674290D+01 -.848285334489D-08
      .352514683652D-09  .100000000000D+01  .236300000000D+04  .000000000000D+00
      .200000000000D+01  .000000000000D+00  .558793544769D-08  .730000000000D+02
      .455886000000D+06  .400000000000D+01
";
        let d = parse(text).unwrap();
        assert_eq!(d.skipped.non_gps_records, 1);
        assert_eq!(d.ephemerides.len(), 1);
        let e = &d.ephemerides[0];
        assert_eq!((e.prn, e.week, e.iode, e.iodc), (25, 2363, 73, 73));
        assert_eq!(e.toe_s, 460_800.0);
        assert_eq!(e.toc_s, 460_800.0);
        assert_eq!(e.fit_interval_h, 4.0);
        assert_eq!(d.iono.unwrap().alpha[0], 0.2794e-07);
        assert!(d.utc.is_none(), "no LEAP SECONDS record");
    }
}
