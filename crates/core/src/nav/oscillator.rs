//! Receiver oscillator models: the power-law noise coefficients of the
//! fractional frequency y(t) and the initial frequency accuracy.
//!
//! One-sided PSD `S_y(f) = h0 + h_minus_1 / f + h_minus_2 / f^2` (white FM,
//! flicker FM, random-walk FM; the phase-noise terms are negligible for
//! coasting). Presets live as data in `config/oscillators/*.toml`, each naming
//! its source, and are embedded in the binary at compile time so that it works
//! from any directory; users load their own file with [`Oscillator::load`].
//! Files are parsed strictly (unknown keys are errors) and every number is
//! checked, naming its key, like `config.rs`.

use std::f64::consts::{LN_2, PI};
use std::path::{Path, PathBuf};

use serde::Deserialize;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OscillatorError {
    #[error("{path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    /// `origin` is the file path, or `preset NAME` for an embedded preset.
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("{key} = {value}: {why}")]
    Invalid {
        key: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error("unknown oscillator preset {name:?}; known presets: {known}")]
    UnknownPreset { name: String, known: String },
}

/// An oscillator class: fractional-frequency power-law coefficients (one-sided
/// PSD, dimensionless h values, `S_y` in 1/Hz) and its initial frequency offset.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Oscillator {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// The reference the numbers come from.
    #[serde(default)]
    pub source: String,
    /// White FM coefficient.
    pub h0: f64,
    /// Flicker FM coefficient.
    pub h_minus_1: f64,
    /// Random-walk FM coefficient.
    pub h_minus_2: f64,
    /// Fractional 1-sigma initial frequency offset (the deterministic drift's
    /// prior), e.g. 0.5e-6 for a TCXO.
    pub frequency_accuracy: f64,
    /// The published Allan deviation at 1 s, kept for a check against
    /// [`Oscillator::allan_deviation`]; not used by the models.
    #[serde(default)]
    pub sigma_y_1s: Option<f64>,
}

/// The shipped presets, embedded at compile time: (name, TOML text).
const PRESETS: [(&str, &str); 8] = [
    (
        "tcxo-unknown",
        include_str!("../../../../config/oscillators/tcxo-unknown.toml"),
    ),
    ("tcxo-low", include_str!("../../../../config/oscillators/tcxo-low.toml")),
    (
        "tcxo-high",
        include_str!("../../../../config/oscillators/tcxo-high.toml"),
    ),
    ("ocxo", include_str!("../../../../config/oscillators/ocxo.toml")),
    ("rubidium", include_str!("../../../../config/oscillators/rubidium.toml")),
    ("cesium", include_str!("../../../../config/oscillators/cesium.toml")),
    (
        "rb1-paper",
        include_str!("../../../../config/oscillators/rb1-paper.toml"),
    ),
    ("csac", include_str!("../../../../config/oscillators/csac.toml")),
];

impl Oscillator {
    /// The shipped preset `name` (see [`Oscillator::presets`]).
    pub fn preset(name: &str) -> Result<Oscillator, OscillatorError> {
        let text = PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, text)| *text)
            .ok_or_else(|| OscillatorError::UnknownPreset {
                name: name.to_string(),
                known: Self::presets().collect::<Vec<_>>().join(", "),
            })?;
        Self::parse_from(text, format!("preset {name}"))
    }

    /// A preset name, a preset file (anything with a path separator or ending in
    /// `.toml`), or "none" (no oscillator model: `Ok(None)`).
    pub fn resolve(choice: &str) -> Result<Option<Oscillator>, OscillatorError> {
        if choice == "none" {
            return Ok(None);
        }
        if choice.ends_with(".toml") || choice.contains('/') {
            return Oscillator::load(Path::new(choice)).map(Some);
        }
        Oscillator::preset(choice).map(Some)
    }

    /// Names of the shipped presets.
    pub fn presets() -> impl Iterator<Item = &'static str> {
        PRESETS.iter().map(|(name, _)| *name)
    }

    /// A user's oscillator file (same keys as the presets).
    pub fn load(path: &Path) -> Result<Oscillator, OscillatorError> {
        let text = crate::check::read_text_capped(path, crate::check::MAX_TEXT_FILE_BYTES).map_err(|source| {
            OscillatorError::Read {
                path: path.to_path_buf(),
                source,
            }
        })?;
        Self::parse_from(&text, path.display().to_string())
    }

    /// Parses and validates TOML text.
    pub fn parse(text: &str) -> Result<Oscillator, OscillatorError> {
        Self::parse_from(text, "oscillator".to_string())
    }

    fn parse_from(text: &str, origin: String) -> Result<Oscillator, OscillatorError> {
        let osc: Oscillator = toml::from_str(text).map_err(|e| OscillatorError::Parse {
            origin,
            message: e.message().to_string(),
        })?;
        osc.validate()?;
        Ok(osc)
    }

    /// Every h finite and >= 0, at least one > 0; the accuracy finite and >= 0.
    pub fn validate(&self) -> Result<(), OscillatorError> {
        for (key, value) in [
            ("h0", self.h0),
            ("h_minus_1", self.h_minus_1),
            ("h_minus_2", self.h_minus_2),
        ] {
            check(key, value, value >= 0.0, "must be finite and >= 0")?;
        }
        check(
            "h0 + h_minus_1 + h_minus_2",
            self.h0 + self.h_minus_1 + self.h_minus_2,
            self.h0 > 0.0 || self.h_minus_1 > 0.0 || self.h_minus_2 > 0.0,
            "at least one h coefficient must be positive",
        )?;
        check(
            "frequency_accuracy",
            self.frequency_accuracy,
            self.frequency_accuracy >= 0.0,
            "must be finite and >= 0 (fractional, 1 sigma)",
        )?;
        if let Some(s) = self.sigma_y_1s {
            check("sigma_y_1s", s, s > 0.0, "must be positive")?;
        }
        Ok(())
    }

    /// Allan variance of the power-law model at averaging time `tau_s`:
    /// `h0/(2 tau) + 2 ln2 h_-1 + (2 pi^2/3) h_-2 tau`. NaN unless tau > 0.
    pub fn allan_variance(&self, tau_s: f64) -> f64 {
        if tau_s.is_nan() || tau_s <= 0.0 {
            return f64::NAN;
        }
        self.h0 / (2.0 * tau_s) + 2.0 * LN_2 * self.h_minus_1 + (2.0 * PI * PI / 3.0) * self.h_minus_2 * tau_s
    }

    /// Allan deviation `sigma_y(tau)` of the power-law model (dimensionless).
    pub fn allan_deviation(&self, tau_s: f64) -> f64 {
        self.allan_variance(tau_s).sqrt()
    }
}

fn check(key: &'static str, value: f64, ok: bool, why: &'static str) -> Result<(), OscillatorError> {
    crate::check::check_value(key, value, ok, why, |key, value, why| OscillatorError::Invalid {
        key,
        value,
        why,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every preset parses, is named as its file, cites a source, and its model
    /// Allan deviation at 1 s matches the published sigma_y(1 s) within 10%.
    ///
    /// What the formula gives (sqrt(h0/2 + 2 ln2 h_-1 + 6.58 h_-2)):
    /// tcxo-low 4.91e-10 (table 4.9e-10), tcxo-high 3.64e-10 (3.6e-10),
    /// ocxo 2.24e-12 (2.2e-12), csac 3.00e-10 (3e-10, its fit point), and
    /// rubidium 1.0003e-11, cesium 1.00003e-11, rb1-paper 1.0005e-10 against
    /// the tables' 1e-11, 1e-11 and 1e-10: no mismatch. For these three atomic
    /// standards white FM alone gives sqrt(h0/2) = 1e-11 (1e-10 for Rb 1), so
    /// the published 1-s value checks h0 only: their flicker and random-walk
    /// terms are < 0.1% of the variance at 1 s and are not tested by it.
    #[test]
    fn presets_parse_and_match_their_published_sigma_y_1s() {
        let names: Vec<_> = Oscillator::presets().collect();
        assert_eq!(names.len(), 8);
        for name in names {
            let osc = Oscillator::preset(name).unwrap();
            assert_eq!(osc.name, name);
            assert!(!osc.source.is_empty() && !osc.description.is_empty(), "{name}");
            assert!(osc.frequency_accuracy > 0.0, "{name}");
            // tcxo-unknown is ours (derived from tcxo-low), not a published table row
            if name != "tcxo-unknown" {
                let published = osc.sigma_y_1s.unwrap_or_else(|| panic!("{name}: no sigma_y_1s"));
                let model = osc.allan_deviation(1.0);
                assert!(
                    (model / published - 1.0).abs() < 0.10,
                    "{name}: model {model:e}, published {published:e}"
                );
            }
            // The shipped file on disk is the embedded one.
            let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../config/oscillators/{name}.toml"));
            assert_eq!(Oscillator::load(&path).unwrap(), osc);
        }
        let csac = Oscillator::preset("csac").unwrap();
        assert!(csac.description.contains("SA.45s"));
        assert!(csac.source.contains("Fit") && csac.source.contains("not a published"));
    }

    #[test]
    fn every_file_in_the_preset_folder_is_a_preset() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/oscillators");
        let mut on_disk: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
        on_disk.sort();
        let mut embedded: Vec<String> = Oscillator::presets().map(str::to_string).collect();
        embedded.sort();
        assert_eq!(on_disk, embedded);
    }

    #[test]
    fn allan_deviation_follows_the_power_law_terms() {
        let osc = Oscillator::parse("name = \"x\"\nh0 = 2e-20\nh_minus_1 = 0\nh_minus_2 = 0\nfrequency_accuracy = 0\n")
            .unwrap();
        assert!((osc.allan_deviation(100.0) - 1e-11).abs() < 1e-24);
        let flicker = Oscillator {
            h0: 0.0,
            h_minus_1: 1e-22,
            ..osc.clone()
        };
        let flat = (2.0 * LN_2 * 1e-22f64).sqrt();
        for tau in [1.0, 37.0, 1e4] {
            assert!((flicker.allan_deviation(tau) / flat - 1.0).abs() < 1e-12);
        }
        let rw = Oscillator {
            h0: 0.0,
            h_minus_2: 3.0 / (2.0 * PI * PI),
            ..osc.clone()
        };
        assert!((rw.allan_variance(4.0) - 4.0).abs() < 1e-12);
        assert!(osc.allan_deviation(0.0).is_nan() && osc.allan_deviation(f64::NAN).is_nan());
    }

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let base = "name = \"x\"\nh0 = 1e-20\nh_minus_1 = 1e-22\nh_minus_2 = 1e-24\nfrequency_accuracy = 1e-7\n";
        assert!(Oscillator::parse(base).is_ok());
        let e = Oscillator::parse(&format!("{base}h_minus_3 = 1e-30\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("h_minus_3"), "{e}");
        let e = Oscillator::parse(&base.replace("h_minus_1 = 1e-22", "h_minus_1 = -1e-22"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("h_minus_1 = "), "{e}");
        let e = Oscillator::parse(&base.replace("h0 = 1e-20", "h0 = nan"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("h0 = NaN"), "{e}");
        let e = Oscillator::parse(&base.replace("h_minus_2 = 1e-24", "h_minus_2 = inf"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("h_minus_2 = inf"), "{e}");
        let zeros = "name = \"x\"\nh0 = 0\nh_minus_1 = 0.0\nh_minus_2 = 0\nfrequency_accuracy = 1e-7\n";
        let e = Oscillator::parse(zeros).unwrap_err().to_string();
        assert!(e.contains("at least one"), "{e}");
        let e = Oscillator::parse(&base.replace("1e-7", "-1e-7"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("frequency_accuracy = "), "{e}");
        let e = Oscillator::parse(&format!("{base}sigma_y_1s = 0\n"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("sigma_y_1s = 0"), "{e}");
        let e = Oscillator::parse(&base.replace("frequency_accuracy = 1e-7\n", ""))
            .unwrap_err()
            .to_string();
        assert!(e.contains("frequency_accuracy"), "{e}");
    }

    #[test]
    fn user_files_load_and_name_their_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mine.toml");
        std::fs::write(
            &path,
            "name = \"mine\"\nh0 = 1e-20\nh_minus_1 = 0\nh_minus_2 = 1e-26\nfrequency_accuracy = 1e-9\n",
        )
        .unwrap();
        let osc = Oscillator::load(&path).unwrap();
        assert_eq!(
            (osc.name.as_str(), osc.source.as_str(), osc.sigma_y_1s),
            ("mine", "", None)
        );
        std::fs::write(
            &path,
            "name = \"mine\"\nh0 = 1e-20\nh_minus_1 = 0\nh_minus_2 = 0\nfrequency_accuracy = 1e-9\nextra = 1\n",
        )
        .unwrap();
        let e = Oscillator::load(&path).unwrap_err().to_string();
        assert!(e.contains("mine.toml") && e.contains("extra"), "{e}");
        let e = Oscillator::load(&dir.path().join("missing.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.toml"), "{e}");
    }

    #[test]
    fn unknown_presets_list_the_known_ones() {
        let e = Oscillator::preset("hydrogen-maser").unwrap_err().to_string();
        assert!(e.contains("hydrogen-maser"), "{e}");
        for name in Oscillator::presets() {
            assert!(e.contains(name), "{e} lacks {name}");
        }
    }
}
