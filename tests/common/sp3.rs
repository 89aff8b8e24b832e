//! A small SP3-c/d precise-orbit reader for the tests that check broadcast
//! orbits against it (tests/orbits.rs: GPS, tests/galileo.rs: Galileo).

use coastnav_core::gnss::constants::C_MPS;
use coastnav_core::gnss::time::GpsTime;
use nalgebra::Vector3;

/// SP3 "bad or absent" clock value, microseconds.
const SP3_BAD_CLOCK_US: f64 = 999_999.0;

/// One satellite at one SP3 epoch: position (m, centre of mass, ECEF) and clock (s),
/// `None` when the file flags it bad.
pub struct Sp3Sat {
    pub prn: u8,
    pub pos_m: Vector3<f64>,
    pub clock_s: Option<f64>,
}

pub struct Sp3Epoch {
    pub t: GpsTime,
    pub sats: Vec<Sp3Sat>,
}

/// A small SP3-c/d reader for the position records of one system (`system`: 'G',
/// 'E', ...). Only GPST files are accepted, so the epoch lines convert straight to
/// GPS time.
pub fn read_sp3(text: &str, system: char) -> Vec<Sp3Epoch> {
    let tag = format!("P{system}");
    let mut lines = text.lines();
    let first = lines.next().expect("SP3 header");
    assert!(first.starts_with("#c") || first.starts_with("#d"), "SP3-c/d: {first:?}");
    assert_eq!(&first[2..3], "P", "position file");
    let n_epochs: usize = first[32..39].trim().parse().expect("epoch count");
    let mut epochs: Vec<Sp3Epoch> = Vec::with_capacity(n_epochs);
    let mut time_system_seen = false;
    for line in lines {
        if line.starts_with("%c") && !time_system_seen {
            // First %c line: file type (cols 4-5) and time system (cols 10-12).
            assert_eq!(line[9..12].trim(), "GPS", "time system");
            time_system_seen = true;
        } else if let Some(rest) = line.strip_prefix("* ") {
            let f: Vec<&str> = rest.split_whitespace().collect();
            assert_eq!(f.len(), 6, "epoch line {line:?}");
            let n = |k: usize| f[k].parse::<u32>().expect("epoch field");
            let sec: f64 = f[5].parse().expect("epoch seconds");
            let t = GpsTime::from_calendar(n(0) as i32, n(1), n(2), n(3), n(4), sec).expect("valid epoch");
            epochs.push(Sp3Epoch { t, sats: Vec::new() });
        } else if let Some(rest) = line.strip_prefix(tag.as_str()) {
            let epoch = epochs.last_mut().expect("position record before the first epoch");
            let prn: u8 = rest[..2].trim().parse().expect("PRN");
            // x, y, z (km) and clock (us): 4 x F14.6 from column 5.
            let v: Vec<f64> = (0..4)
                .map(|k| {
                    let s = rest.get(2 + 14 * k..16 + 14 * k).unwrap_or("").trim();
                    if s.is_empty() {
                        SP3_BAD_CLOCK_US
                    } else {
                        s.parse().expect("SP3 number")
                    }
                })
                .collect();
            let pos_m = Vector3::new(v[0], v[1], v[2]) * 1e3;
            if pos_m.norm() == 0.0 {
                continue;
            }
            let clock_s = (v[3].abs() < SP3_BAD_CLOCK_US).then_some(v[3] * 1e-6);
            epoch.sats.push(Sp3Sat { prn, pos_m, clock_s });
        } else if line.starts_with("EOF") {
            break;
        }
    }
    assert!(time_system_seen, "no %c line");
    assert_eq!(epochs.len(), n_epochs, "epoch count in header");
    epochs
}

/// The periodic relativistic clock term of satellite `prn` at epoch `i`, s, which
/// IGS clocks leave out: -2 r.v / c^2, the velocity from the neighbouring epochs'
/// positions. None at the file's ends or where a neighbour lacks the satellite.
pub fn relativistic_s(sp3: &[Sp3Epoch], i: usize, prn: u8) -> Option<f64> {
    let pos_at = |k: usize| sp3.get(k)?.sats.iter().find(|s| s.prn == prn).map(|s| s.pos_m);
    let j = i.checked_sub(1)?;
    let (here, before, after) = (pos_at(i)?, pos_at(j)?, pos_at(i + 1)?);
    let v = (after - before) / sp3[i + 1].t.diff_s(&sp3[j].t);
    Some(-2.0 * here.dot(&v) / (C_MPS * C_MPS))
}
