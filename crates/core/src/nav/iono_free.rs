//! The dual-frequency ionosphere-free combination (`solver.frequencies = "dual"`):
//! P_IF = (f1^2 P1 - f2^2 P2) / (f1^2 - f2^2), the first-order ionosphere (40.3 TEC /
//! f^2) cancelled; its carrier alike; the satellite clock of the pair's reference;
//! the combination's noise factor for the error model (docs/measurement-model.md).

use arrayvec::ArrayVec;

use crate::gnss::constants::C_MPS;
use crate::gnss::ephemeris::{EphemerisIssue, NavStore};
use crate::gnss::galileo::GalNavSource;
use crate::gnss::sat_id::{Gnss, SatId};
use crate::gnss::signal::{Pair, Signal};
use crate::gnss::time::GpsTime;
use crate::nav::measurement::{prepare, Prepared, Unused};
use crate::obs::{EpochObs, SatObs, SecondObs, MAX_SV};

/// Which signals a fix measures with (`solver.frequencies`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Frequencies {
    /// L1 C/A and E1 with the broadcast ionosphere model.
    #[default]
    Single,
    /// The iono-free combination wherever a satellite has its second signal; L1/E1
    /// with the broadcast model where it has not.
    Dual,
}

/// What the pair's satellite clock adds to the single-frequency one the
/// ephemeris gives (`SatState::clock_s`), s. GPS: the broadcast clock is the L1/L2
/// P(Y) pair's (IS-GPS-200 20.3.3.3.3.2), the single-frequency clock has TGD
/// taken off: it goes back. The L1 C/A - P(Y) code bias (and L2C's or L5's
/// inter-signal corrections) is not corrected: no DCB file, as RTKLIB does
/// without one. Galileo (the I/NAV set, clock of E1/E5b): the E1 clock is that
/// less BGD(E1,E5b); E1/E5a's is the E1 clock plus BGD(E1,E5a) (OS SIS ICD 5.1.5),
/// both BGDs being in I/NAV word 5. QZSS as GPS (its LNAV's TGD). BeiDou: the
/// D1/D2 clock is B3I's, each other signal's is it less its group delay (B1I TGD1, B2I TGD2: BDS-SIS-ICD-B1I-3.0
/// 5.2.4.10), so the pair's is `clock - a1 TGD1 - a2 TGD2` (TGD of B3I: zero) and
/// the B1I clock, `clock - TGD1`, needs `a2 (TGD1 - TGD2)` added, a2 = 1 - a1
/// (RTKLIB's pntpos.c forms B1I/B2I alike).
fn clock_offset_s(pair: &Pair, sat: SatId, t_rx: &GpsTime, nav: &NavStore) -> Result<f64, Unused> {
    let prn = sat.prn();
    Ok(match sat.gnss() {
        Gnss::Galileo => {
            let e = nav
                .galileo
                .select(prn, GalNavSource::Inav, t_rx)
                .map_err(Unused::Ephemeris)?;
            match pair.second {
                Signal::GalE5a => e.bgd_e1e5a_s,
                _ => e.bgd_e1e5b_s,
            }
        }
        Gnss::Beidou => {
            let e = nav.beidou.select(prn, t_rx).map_err(Unused::Ephemeris)?;
            let tgd_second_s = match pair.second {
                Signal::BdsB2i => e.tgd2_s,
                _ => 0.0,
            };
            pair.coefficients().1 * (e.tgd1_s - tgd_second_s)
        }
        // QZSS's LNAV clock and TGD are GPS's (IS-QZSS-PNT)
        Gnss::Qzss => nav.qzss_set(prn, t_rx).map_err(Unused::Ephemeris)?.tgd_s,
        _ => nav.select(prn, t_rx).map_err(Unused::Ephemeris)?.tgd_s,
    })
}

/// One satellite's combination as the epoch measured it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Combined {
    pub pair: Pair,
    /// The weaker signal's C/N0, dB-Hz: what the noise model scales with.
    pub cno_dbhz: f64,
    /// The receiver's sigmas of both codes combined, m, when it gives both.
    pub pr_sigma_m: Option<f64>,
}

/// The iono-free combination of a satellite that has both signals: its observation
/// with the combined code (L1 P(Y) with L2 P(Y) where both are tracked, else
/// L1 C/A, E1 or B1I with the second), the combined carrier (in cycles of the first
/// signal, so that the smoother carries it as it carries that one's: no ionospheric
/// divergence) when both
/// carriers are tracked, the lock time the shorter one's; the Doppler stays L1's.
pub fn combine(s: &SatObs) -> Option<(SatObs, Combined)> {
    let second = s.second?;
    let (first, first_code_m) = match second.l1p_code_m {
        Some(p1) if second.signal == Signal::GpsL2p => (Signal::GpsL1p, p1),
        _ => (s.signal, s.pseudorange_m),
    };
    let pair = Pair::new(first, second.signal).filter(|p| p.second.of_satellites_of(s.sat.gnss()))?;
    if !(first_code_m.is_finite() && second.pseudorange_m.is_finite()) {
        return None;
    }
    let (a1, a2) = pair.coefficients();
    let wavelength_m = |sig: Signal| C_MPS / sig.freq_hz();
    let carrier_cycles = s.carrier_cycles.zip(second.carrier_cycles).map(|(c1, c2)| {
        pair.combine(c1 * wavelength_m(pair.first), c2 * wavelength_m(pair.second)) / wavelength_m(s.signal)
    });
    let lock_time_s = match (s.lock_time_s, second.lock_time_s) {
        (Some(l1), Some(l2)) => Some(l1.min(l2)),
        (l1, l2) => l1.or(l2),
    };
    let cno = weaker_cno(s.cno_dbhz, &second);
    let pr_sigma_m = s
        .pr_sigma_m
        .zip(second.pr_sigma_m)
        .map(|(s1, s2)| (a1 * s1).hypot(a2 * s2));
    let obs = SatObs {
        pseudorange_m: pair.combine(first_code_m, second.pseudorange_m),
        carrier_cycles,
        lock_time_s,
        second: None,
        ..*s
    };
    Some((
        obs,
        Combined {
            pair,
            cno_dbhz: cno,
            pr_sigma_m,
        },
    ))
}

/// The lower of two C/N0s, an unknown (0) one left out.
fn weaker_cno(first_dbhz: f64, second: &SecondObs) -> f64 {
    match (first_dbhz > 0.0, second.cno_dbhz > 0.0) {
        (true, true) => first_dbhz.min(second.cno_dbhz),
        (false, _) => second.cno_dbhz,
        (true, false) => first_dbhz,
    }
}

/// The epoch a dual-frequency fix measures: every satellite with both signals
/// (its second one not flagged unhealthy) replaced by its combination (returned
/// beside it, by position), the others left as they are (L1/E1 alone, the broadcast
/// ionosphere model).
pub fn combine_epoch(obs: &mut EpochObs, nav: &NavStore) -> ArrayVec<Option<Combined>, MAX_SV> {
    let t = obs.time;
    obs.sats
        .iter_mut()
        .map(|s| {
            let (combined, c) = combine(s).filter(|(_, c)| second_healthy(s.sat.prn(), c.pair.second, &t, nav))?;
            *s = combined;
            Some(c)
        })
        .collect()
}

/// Whether the broadcast health of a Galileo second signal allows it: E5b's HS and
/// DVS from the I/NAV set (word 5), E5a's from an F/NAV set when there is one (I/NAV
/// does not carry them). No set: the ephemeris check decides later. GPS LNAV has no
/// per-signal L2/L5 health that the decoder keeps: allowed.
fn second_healthy(prn: u8, second: Signal, t: &GpsTime, nav: &NavStore) -> bool {
    match second {
        Signal::GalE5b => nav
            .galileo
            .select(prn, GalNavSource::Inav, t)
            .map_or(true, |e| e.health.e5b.ok()),
        // an F/NAV set is selected only while E5a is healthy
        Signal::GalE5a => !matches!(
            nav.galileo.select(prn, GalNavSource::Fnav, t),
            Err(EphemerisIssue::Unhealthy)
        ),
        _ => true,
    }
}

/// [`prepare`] for a combined observation: the pair's clock, its C/N0 and sigma.
pub fn prepare_combined(obs: &SatObs, c: &Combined, t_rx: &GpsTime, nav: &NavStore) -> Result<Prepared, Unused> {
    let mut p = prepare(obs, t_rx, nav)?;
    p.state.clock_s += clock_offset_s(&c.pair, obs.sat, t_rx, nav)?;
    p.cno_dbhz = c.cno_dbhz;
    p.pr_sigma_m = c.pr_sigma_m;
    p.iono_free = Some(c.pair);
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gnss::constants::L1_HZ;
    use crate::gnss::sat_id::SatId;
    use crate::gnss::signal::B1I_HZ;

    fn pair(second: Signal) -> Pair {
        Pair::new(Signal::primary(second.gnss()), second).unwrap()
    }

    #[test]
    fn noise_factors_of_the_add() {
        // sqrt(f1^4 + f2^4) / (f1^2 - f2^2), the figures the ARAIM ADD quotes
        assert!((pair(Signal::GpsL2p).noise_factor() - 2.978).abs() < 1e-3);
        assert!((pair(Signal::GpsL5).noise_factor() - 2.588).abs() < 1e-3);
        assert!((pair(Signal::GalE5a).noise_factor() - 2.588).abs() < 1e-3);
        assert!((pair(Signal::GalE5b).noise_factor() - 2.809).abs() < 1e-3);
        assert_eq!(Pair::new(Signal::GpsL1ca, Signal::GpsL1p), None);
        assert_eq!(Pair::new(Signal::GpsL1ca, Signal::GalE5a), None);
        assert_eq!(Pair::new(Signal::GpsL1p, Signal::GpsL2p).unwrap().as_str(), "L1P+L2P");
    }

    #[test]
    fn the_ionosphere_cancels_and_the_range_stays() {
        // 40.3 TEC / f^2 on the codes (and with the opposite sign on the carriers)
        let tec = 5.0e17;
        for second in [Signal::GpsL2p, Signal::GpsL5, Signal::GalE5b] {
            let p = pair(second);
            let iono = |s: Signal| 40.3 * tec / s.freq_hz().powi(2);
            let range = 2.2e7;
            let combined = p.combine(range + iono(p.first), range + iono(second));
            assert!((combined - range).abs() < 1e-6, "{second:?}: {}", combined - range);
            assert!(iono(p.first) > 8.0);
        }
    }

    #[test]
    fn a_satellite_with_both_signals_becomes_its_combination() {
        let p = pair(Signal::GpsL2p);
        let (f1, f2) = (L1_HZ, Signal::GpsL2p.freq_hz());
        let (range, i1) = (2.1e7, 6.0);
        let i2 = i1 * (f1 / f2).powi(2);
        let (l1, l2) = (C_MPS / f1, C_MPS / f2);
        let s = SatObs {
            sat: SatId::gps(7),
            signal: Signal::GpsL1ca,
            pseudorange_m: range + i1,
            carrier_cycles: Some((range - i1 + 1000.0 * l1) / l1),
            doppler_hz: Some(100.0),
            cno_dbhz: 47.0,
            pr_sigma_m: Some(0.3),
            lock_time_s: Some(50.0),
            second: Some(SecondObs {
                signal: Signal::GpsL2p,
                pseudorange_m: range + i2,
                carrier_cycles: Some((range - i2 + 700.0 * l2) / l2),
                cno_dbhz: 38.0,
                pr_sigma_m: Some(0.4),
                lock_time_s: Some(20.0),
                l1p_code_m: None,
            }),
        };
        let (obs, c) = combine(&s).unwrap();
        assert!((obs.pseudorange_m - range).abs() < 1e-6);
        let (a1, a2) = p.coefficients();
        let ambiguity_m = a1 * 1000.0 * l1 + a2 * 700.0 * l2;
        assert!((obs.carrier_cycles.unwrap() * l1 - range - ambiguity_m).abs() < 1e-5);
        assert_eq!(
            (obs.lock_time_s, obs.doppler_hz, obs.second),
            (Some(20.0), Some(100.0), None)
        );
        assert_eq!((c.pair, c.cno_dbhz), (p, 38.0));
        assert!((c.pr_sigma_m.unwrap() - (a1 * 0.3).hypot(a2 * 0.4)).abs() < 1e-12);
        // without the second carrier: the code alone, never an L1-only carrier
        let code_only = SatObs {
            second: s.second.map(|x| SecondObs {
                carrier_cycles: None,
                ..x
            }),
            ..s
        };
        assert_eq!(combine(&code_only).unwrap().0.carrier_cycles, None);
        assert_eq!(combine(&SatObs { second: None, ..s }), None);
    }

    /// A Galileo I/NAV set, E5b as flagged, with its BGDs.
    fn galileo_set(e5b_hs: u8) -> crate::gnss::galileo::GalEphemeris {
        use crate::gnss::galileo::{GalEphemeris, GalHealth, SignalHealth};
        use crate::gnss::kepler::Kepler;
        GalEphemeris {
            prn: 11,
            source: GalNavSource::Inav,
            week: 2111,
            toc_s: 345_600.0,
            af0_s: 1.0e-4,
            bgd_e1e5a_s: 2.0e-9,
            bgd_e1e5b_s: 3.0e-9,
            iod_nav: 7,
            sisa_m: 3.12,
            health: GalHealth {
                e5b: SignalHealth { hs: e5b_hs, dvs: false },
                ..Default::default()
            },
            kepler: Kepler {
                toe_s: 345_600.0,
                sqrt_a_sqrtm: 5440.6,
                e: 0.0003,
                i0_rad: 0.98,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    /// E1 + E5b where E5b is healthy (its clock the I/NAV set's own, E1's plus
    /// BGD(E1,E5b)), E1 alone where the set flags E5b; E1 + E5a adds BGD(E1,E5a).
    #[test]
    fn galileo_pairs_take_their_clock_and_health() {
        let t = GpsTime::new(2111, 346_000.0);
        let obs = |second: Signal| SatObs {
            sat: SatId::new(Gnss::Galileo, 11).unwrap(),
            signal: Signal::GalE1,
            pseudorange_m: 2.4e7,
            carrier_cycles: None,
            doppler_hz: None,
            cno_dbhz: 45.0,
            pr_sigma_m: None,
            lock_time_s: None,
            second: Some(SecondObs {
                signal: second,
                pseudorange_m: 2.4e7 + 5.0,
                carrier_cycles: None,
                cno_dbhz: 40.0,
                pr_sigma_m: None,
                lock_time_s: None,
                l1p_code_m: None,
            }),
        };
        let epoch = |second: Signal| {
            let mut e = EpochObs {
                time: t,
                ..Default::default()
            };
            e.sats.push(obs(second));
            e
        };
        for (hs, combined) in [(0, true), (1, false)] {
            let mut nav = NavStore::new();
            assert!(nav.galileo.insert(galileo_set(hs)));
            let mut e = epoch(Signal::GalE5b);
            let pairs = combine_epoch(&mut e, &nav);
            assert_eq!(pairs[0].is_some(), combined, "E5b HS {hs}");
            assert_eq!(e.sats[0].second.is_none(), combined);
            if let Some(c) = pairs[0] {
                let single = prepare(&obs(Signal::GalE5b), &t, &nav).unwrap();
                let dual = prepare_combined(&e.sats[0], &c, &t, &nav).unwrap();
                assert_eq!(dual.iono_free.map(|p| p.as_str()), Some("E1+E5b"));
                assert!((dual.state.clock_s - single.state.clock_s - 3.0e-9).abs() < 1e-15);
                let mut e5a = epoch(Signal::GalE5a);
                let c = combine_epoch(&mut e5a, &nav)[0].unwrap();
                let dual = prepare_combined(&e5a.sats[0], &c, &t, &nav).unwrap();
                assert!((dual.state.clock_s - single.state.clock_s - 2.0e-9).abs() < 1e-12);
            }
        }
    }

    /// BeiDou's pairs: the D1/D2 clock is B3I's, so B1I + B3I's clock is the B1I
    /// one plus a2 TGD1, B1I + B2I's plus a2 (TGD1 - TGD2) (C05: TGD1 0.1 ns, TGD2
    /// -9.3 ns); the combined carrier stays in B1I cycles, the smoother's unit.
    #[test]
    fn beidou_pairs_take_the_b3i_clock_less_their_group_delays() {
        let e = crate::gnss::beidou::tests::c05();
        let mut nav = NavStore::new();
        assert!(nav.beidou.insert(e));
        let t = GpsTime::new(2111, 346_000.0);
        let (range, i1) = (3.8e7, 5.0);
        let s = |second: Signal| {
            let i2 = i1 * (B1I_HZ / second.freq_hz()).powi(2);
            SatObs {
                sat: SatId::new(Gnss::Beidou, 5).unwrap(),
                signal: Signal::BdsB1i,
                pseudorange_m: range + i1,
                carrier_cycles: Some((range - i1) / Signal::BdsB1i.wavelength_m()),
                doppler_hz: None,
                cno_dbhz: 40.0,
                pr_sigma_m: None,
                lock_time_s: None,
                second: Some(SecondObs {
                    signal: second,
                    pseudorange_m: range + i2,
                    carrier_cycles: Some((range - i2) / second.wavelength_m()),
                    cno_dbhz: 38.0,
                    pr_sigma_m: None,
                    lock_time_s: None,
                    l1p_code_m: None,
                }),
            }
        };
        let single = prepare(&s(Signal::BdsB3i), &t, &nav).unwrap();
        for (second, tgd_second_s, name) in [(Signal::BdsB3i, 0.0, "B1I+B3I"), (Signal::BdsB2i, e.tgd2_s, "B1I+B2I")] {
            let (obs, c) = combine(&s(second)).unwrap();
            assert!((obs.pseudorange_m - range).abs() < 1e-6, "{name}");
            assert!((obs.carrier_cycles.unwrap() * Signal::BdsB1i.wavelength_m() - range).abs() < 1e-6);
            let dual = prepare_combined(&obs, &c, &t, &nav).unwrap();
            assert_eq!(dual.iono_free.map(|p| p.as_str()), Some(name));
            let a2 = c.pair.coefficients().1;
            let want_s = a2 * (e.tgd1_s - tgd_second_s);
            assert!(
                (dual.state.clock_s - single.state.clock_s - want_s).abs() < 1e-15,
                "{name}"
            );
        }
        // B3I + B1C (an X20) or B3I + B2I make no pair: the first must be B1I
        assert_eq!(Pair::new(Signal::BdsB3i, Signal::BdsB2i), None);
        assert!((Pair::new(Signal::BdsB1i, Signal::BdsB3i).unwrap().noise_factor() - 3.53).abs() < 0.01);
        assert!((Pair::new(Signal::BdsB1i, Signal::BdsB2i).unwrap().noise_factor() - 2.90).abs() < 0.01);
    }

    /// An ionosphere growing by 2 cm/s (L1) for 400 s, seen by a 100-s Hatch filter:
    /// on L1 alone the code-carrier divergence leaves the smoothed code 2 x 0.02 x 100
    /// = 4 m behind; the combination's code and carrier carry no ionosphere, and the
    /// average stays on the range. A track that changes signal restarts.
    #[test]
    fn the_smoothed_combination_does_not_diverge() {
        use crate::nav::smoothing::Smoother;
        let (f1, f2) = (L1_HZ, Signal::GpsL2c.freq_hz());
        let (l1, l2) = (C_MPS / f1, C_MPS / f2);
        let epoch = |k: u32| {
            let t = f64::from(k);
            let (range, i1) = (2.2e7 + 100.0 * t, 3.0 + 0.02 * t);
            let i2 = i1 * (f1 / f2).powi(2);
            let mut e = EpochObs {
                time: GpsTime::new(2100, 1000.0 + t),
                ..Default::default()
            };
            for prn in 1..=4 {
                e.sats.push(SatObs {
                    sat: SatId::gps(prn),
                    signal: Signal::GpsL1ca,
                    pseudorange_m: range + i1,
                    carrier_cycles: Some((range - i1) / l1),
                    doppler_hz: Some(-(100.0 - 0.02) / l1),
                    cno_dbhz: 45.0,
                    pr_sigma_m: None,
                    lock_time_s: Some(t),
                    second: Some(SecondObs {
                        signal: Signal::GpsL2c,
                        pseudorange_m: range + i2,
                        carrier_cycles: Some((range - i2) / l2),
                        cno_dbhz: 45.0,
                        pr_sigma_m: None,
                        lock_time_s: Some(t),
                        l1p_code_m: None,
                    }),
                });
            }
            (e, range, i1)
        };
        let (mut single, mut dual) = (Smoother::new(100.0, 10.0), Smoother::new(100.0, 10.0));
        let mut last = (0.0, 0.0);
        for k in 0..=400 {
            let (raw, range, i1) = epoch(k);
            let mut l1 = raw.clone();
            single.apply(&mut l1);
            let mut combined = raw;
            let pairs = combine_epoch(&mut combined, &NavStore::new());
            let seconds: ArrayVec<Option<Signal>, MAX_SV> = pairs.iter().map(|c| c.map(|c| c.pair.second)).collect();
            // from epoch 200 the first satellite is taken on L1 alone: its track restarts
            if k >= 200 {
                combined.sats[0] = l1.sats[0];
                combined.sats[0].pseudorange_m = range + i1;
            }
            let seconds: ArrayVec<Option<Signal>, MAX_SV> = seconds
                .iter()
                .enumerate()
                .map(|(i, s)| if k >= 200 && i == 0 { None } else { *s })
                .collect();
            dual.apply_signals(&mut combined, &seconds);
            if k == 200 {
                assert_eq!(
                    combined.sats[0].pseudorange_m,
                    range + i1,
                    "restarted from the raw code"
                );
            }
            last = (
                l1.sats[1].pseudorange_m - (range + i1),
                combined.sats[1].pseudorange_m - range,
            );
        }
        let (l1_lag_m, if_error_m) = last;
        // (3.9 m after 400 s: the average has not quite settled)
        assert!((l1_lag_m + 3.9).abs() < 0.05, "L1 alone: {l1_lag_m}");
        assert!(if_error_m.abs() < 1e-3, "iono-free: {if_error_m}");
    }
}
