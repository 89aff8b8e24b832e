//! Which satellite: constellation and PRN, the identity every measurement,
//! ephemeris and report carries once more than GPS is tracked.

use std::fmt;

use serde::{Deserialize, Serialize};

/// A satellite navigation system, in the u-blox gnssId order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Gnss {
    Gps,
    Sbas,
    Galileo,
    Beidou,
    Qzss,
    Glonass,
}

impl Gnss {
    pub const ALL: [Gnss; 6] = [
        Gnss::Gps,
        Gnss::Sbas,
        Gnss::Galileo,
        Gnss::Beidou,
        Gnss::Qzss,
        Gnss::Glonass,
    ];

    /// PRNs (as u-blox and RINEX 3 number them within the system) run 1..=this,
    /// SBAS 120..=158. Sources: IS-GPS-200 (32), Galileo OS SIS ICD (36), BDS ICD
    /// B1I 3.0 (63), IS-QZSS-PNT (u-blox svId 1-10 for PRN 193-202), GLONASS slots
    /// 1-24 plus spares (u-blox svId 1-32), SBAS PRN 120-158 (RTCA DO-229).
    const fn prn_range(self) -> (u8, u8) {
        match self {
            Gnss::Gps => (1, 32),
            Gnss::Sbas => (120, 158),
            Gnss::Galileo => (1, 36),
            Gnss::Beidou => (1, 63),
            Gnss::Qzss => (1, 10),
            Gnss::Glonass => (1, 32),
        }
    }

    const fn slots(self) -> usize {
        let (lo, hi) = self.prn_range();
        (hi - lo + 1) as usize
    }

    /// First dense slot of this system (systems follow each other in `ALL` order).
    const fn first_slot(self) -> usize {
        let mut i = 0;
        let mut first = 0;
        while i < Gnss::ALL.len() {
            if Gnss::ALL[i] as u8 == self as u8 {
                return first;
            }
            first += Gnss::ALL[i].slots();
            i += 1;
        }
        first
    }

    /// The RINEX 3 system letter.
    pub const fn letter(self) -> char {
        match self {
            Gnss::Gps => 'G',
            Gnss::Sbas => 'S',
            Gnss::Galileo => 'E',
            Gnss::Beidou => 'C',
            Gnss::Qzss => 'J',
            Gnss::Glonass => 'R',
        }
    }

    pub fn from_letter(c: char) -> Option<Gnss> {
        Gnss::ALL.into_iter().find(|g| g.letter() == c)
    }

    /// u-blox gnssId (u-blox 8 / M8 and F9 interface descriptions, "GNSS identifiers").
    pub fn from_ubx(gnss_id: u8) -> Option<Gnss> {
        match gnss_id {
            0 => Some(Gnss::Gps),
            1 => Some(Gnss::Sbas),
            2 => Some(Gnss::Galileo),
            3 => Some(Gnss::Beidou),
            5 => Some(Gnss::Qzss),
            6 => Some(Gnss::Glonass),
            _ => None,
        }
    }

    /// The u-blox gnssId of this system.
    pub const fn ubx_id(self) -> u8 {
        match self {
            Gnss::Gps => 0,
            Gnss::Sbas => 1,
            Gnss::Galileo => 2,
            Gnss::Beidou => 3,
            Gnss::Qzss => 5,
            Gnss::Glonass => 6,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Gnss::Gps => "gps",
            Gnss::Sbas => "sbas",
            Gnss::Galileo => "galileo",
            Gnss::Beidou => "beidou",
            Gnss::Qzss => "qzss",
            Gnss::Glonass => "glonass",
        }
    }
}

/// A set of systems: in configuration the list `["gps", "galileo"]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GnssSet(u8);

impl GnssSet {
    pub const fn of(systems: &[Gnss]) -> GnssSet {
        let mut bits = 0;
        let mut i = 0;
        while i < systems.len() {
            bits |= 1 << systems[i] as u8;
            i += 1;
        }
        GnssSet(bits)
    }

    pub const fn contains(self, g: Gnss) -> bool {
        self.0 & (1 << g as u8) != 0
    }

    pub fn iter(self) -> impl Iterator<Item = Gnss> {
        Gnss::ALL.into_iter().filter(move |g| self.contains(*g))
    }

    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// This set and `g`.
    pub const fn with(self, g: Gnss) -> GnssSet {
        GnssSet(self.0 | 1 << g as u8)
    }

    /// How many systems.
    pub const fn len(self) -> usize {
        self.0.count_ones() as usize
    }
}

impl Serialize for GnssSet {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.iter())
    }
}

impl<'de> Deserialize<'de> for GnssSet {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<GnssSet, D::Error> {
        Ok(GnssSet::of(&Vec::<Gnss>::deserialize(d)?))
    }
}

/// Dense slots over every system's PRNs: per-satellite tables are indexed by
/// [`SatId::slot`].
pub const N_SLOTS: usize = Gnss::Glonass.first_slot() + Gnss::Glonass.slots();

/// One satellite. Built only through [`SatId::new`], so the PRN is always in its
/// system's range and [`SatId::slot`] in `0..N_SLOTS`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SatId {
    gnss: Gnss,
    prn: u8,
}

impl SatId {
    pub const fn new(gnss: Gnss, prn: u8) -> Option<SatId> {
        let (lo, hi) = gnss.prn_range();
        if prn >= lo && prn <= hi {
            Some(SatId { gnss, prn })
        } else {
            None
        }
    }

    /// A GPS satellite whose PRN is known to be valid (constants, tests, the
    /// simulator's own constellation). Input goes through [`SatId::new`].
    pub const fn gps(prn: u8) -> SatId {
        match SatId::new(Gnss::Gps, prn) {
            Some(s) => s,
            None => panic!("GPS PRN outside 1..=32"),
        }
    }

    pub const fn gnss(self) -> Gnss {
        self.gnss
    }

    pub const fn prn(self) -> u8 {
        self.prn
    }

    pub const fn is_gps(self) -> bool {
        matches!(self.gnss, Gnss::Gps)
    }

    /// Dense index in `0..N_SLOTS`.
    pub const fn slot(self) -> usize {
        self.gnss.first_slot() + (self.prn - self.gnss.prn_range().0) as usize
    }
}

impl std::str::FromStr for SatId {
    type Err = String;

    /// `G05`, `E11`, `S120`; a bare number is a GPS PRN (lines written before
    /// other systems were tracked).
    fn from_str(s: &str) -> Result<SatId, String> {
        let bad = || format!("`{s}` is not a satellite (G05, E11, ...)");
        let (gnss, digits) = match s.chars().next() {
            Some(c) if c.is_ascii_digit() => (Gnss::Gps, s),
            Some(c) => (Gnss::from_letter(c).ok_or_else(bad)?, &s[c.len_utf8()..]),
            None => return Err(bad()),
        };
        let prn: u8 = digits.parse().map_err(|_| bad())?;
        SatId::new(gnss, prn).ok_or_else(bad)
    }
}

/// Written as `G05`; read from that or from a bare GPS PRN number.
impl Serialize for SatId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for SatId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<SatId, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Either {
            Prn(u8),
            Name(String),
        }
        let parsed = match Either::deserialize(d)? {
            Either::Prn(p) => SatId::new(Gnss::Gps, p).ok_or_else(|| format!("GPS PRN {p} outside 1..=32")),
            Either::Name(n) => n.parse(),
        };
        parsed.map_err(serde::de::Error::custom)
    }
}

impl fmt::Display for SatId {
    /// RINEX 3 style: `G05`, `E11`, `S120` for SBAS.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}{:02}", self.gnss.letter(), self.prn)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_are_dense_and_distinct() {
        let mut seen = vec![false; N_SLOTS];
        for g in Gnss::ALL {
            let (lo, hi) = g.prn_range();
            for prn in lo..=hi {
                let s = SatId::new(g, prn).unwrap().slot();
                assert!(!seen[s], "{g:?} {prn} reuses slot {s}");
                seen[s] = true;
            }
            assert!(SatId::new(g, lo - 1).is_none() && SatId::new(g, hi.saturating_add(1)).is_none() || hi == 255);
        }
        assert!(seen.iter().all(|&s| s));
        assert_eq!(N_SLOTS, 32 + 39 + 36 + 63 + 10 + 32);
    }

    #[test]
    fn names() {
        assert_eq!(SatId::gps(5).to_string(), "G05");
        assert_eq!(SatId::new(Gnss::Galileo, 11).unwrap().to_string(), "E11");
        assert_eq!(SatId::new(Gnss::Sbas, 131).unwrap().to_string(), "S131");
        assert_eq!(Gnss::from_letter('C'), Some(Gnss::Beidou));
        assert_eq!(Gnss::from_ubx(2), Some(Gnss::Galileo));
        assert_eq!(Gnss::from_ubx(4), None);
        assert!(Gnss::ALL.iter().all(|g| Gnss::from_ubx(g.ubx_id()) == Some(*g)));
        assert_eq!(SatId::gps(1).slot(), 0);
    }

    #[test]
    fn sets() {
        let s = GnssSet::of(&[Gnss::Galileo, Gnss::Gps]);
        assert!(s.contains(Gnss::Gps) && s.contains(Gnss::Galileo) && !s.contains(Gnss::Beidou));
        assert_eq!(s.iter().collect::<Vec<_>>(), [Gnss::Gps, Gnss::Galileo]);
        assert_eq!(serde_json::to_string(&s).unwrap(), r#"["gps","galileo"]"#);
        assert_eq!(
            serde_json::from_str::<GnssSet>(r#"["galileo"]"#).unwrap(),
            GnssSet::of(&[Gnss::Galileo])
        );
        assert!(serde_json::from_str::<GnssSet>(r#"["navic"]"#).is_err());
        assert!(GnssSet::default().is_empty());
        assert_eq!(s.with(Gnss::Beidou).len(), 3);
        assert_eq!(s.with(Gnss::Gps), s);
    }

    #[test]
    fn serde_round_trip_and_old_numbers() {
        let e11 = SatId::new(Gnss::Galileo, 11).unwrap();
        assert_eq!(serde_json::to_string(&e11).unwrap(), "\"E11\"");
        assert_eq!(serde_json::from_str::<SatId>("\"E11\"").unwrap(), e11);
        assert_eq!(serde_json::from_str::<SatId>("7").unwrap(), SatId::gps(7));
        assert!(serde_json::from_str::<SatId>("33").is_err());
        assert!(serde_json::from_str::<SatId>("\"E37\"").is_err());
        assert!(serde_json::from_str::<SatId>("\"clock\"").is_err());
        assert!("X01".parse::<SatId>().is_err() && "".parse::<SatId>().is_err());
    }
}
