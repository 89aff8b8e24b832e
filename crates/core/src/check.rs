//! The one rule every number read from a file obeys: finite, and inside its
//! range; the error names the key (the bottom layer: every config section
//! checks itself with [`Keys`]). Shared by every file format's checks (the
//! config sections, oscillator presets, scenarios) so none can forget NaN.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    #[error("{path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    /// A key's value is of the wrong type or shape (the TOML layer's message).
    #[error("{key}: {message}")]
    Key { key: String, message: String },
    #[error("{key}: {message}")]
    Oscillator { key: String, message: String },
    #[error("{key} = {value:?}: {why}")]
    InvalidText { key: String, value: String, why: String },
    /// `value` in Debug form: 1e308 stays short, 2.0 reads as a number.
    #[error("{key} = {value:?}: {why}")]
    Invalid { key: String, value: f64, why: &'static str },
}

impl ConfigError {
    /// The full key the error is about (`solver.araim.p_sat`), when it is about one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Key { key, .. }
            | ConfigError::Oscillator { key, .. }
            | ConfigError::InvalidText { key, .. }
            | ConfigError::Invalid { key, .. } => Some(key),
            ConfigError::Read { .. } | ConfigError::Parse { .. } => None,
        }
    }
}

/// The keys of one section under its prefix (`solver.araim`): every check is
/// written next to the field it checks, and its error names the full key.
#[derive(Debug, Clone, Copy)]
pub struct Keys<'a>(pub &'a str);

impl Keys<'_> {
    /// `prefix.name` (just `name` at the top level).
    pub fn key(&self, name: &str) -> String {
        if self.0.is_empty() {
            name.to_string()
        } else {
            format!("{}.{name}", self.0)
        }
    }

    /// `ok` holds and `value` is finite (NaN and infinities never pass).
    pub fn check(&self, name: &str, value: f64, ok: bool, why: &'static str) -> Result<(), ConfigError> {
        check_value(name, value, ok, why, |name, value, why| ConfigError::Invalid {
            key: self.key(name),
            value,
            why,
        })
    }

    /// `value` is finite and within `lo..=hi`.
    pub fn within(&self, name: &str, value: f64, lo: f64, hi: f64, why: &'static str) -> Result<(), ConfigError> {
        self.check(name, value, (lo..=hi).contains(&value), why)
    }

    /// `value` is finite and within `lo < value <= hi`.
    pub fn above(&self, name: &str, value: f64, lo: f64, hi: f64, why: &'static str) -> Result<(), ConfigError> {
        self.check(name, value, value > lo && value <= hi, why)
    }

    /// A probability or budget strictly inside (0, 1).
    pub fn probability(&self, name: &str, value: f64, why: &'static str) -> Result<(), ConfigError> {
        self.check(name, value, value > 0.0 && value < 1.0, why)
    }
}

/// `ok` must hold and `value` be finite (NaN and infinities are never valid);
/// otherwise the error `invalid` makes of the key, the value and why.
pub fn check_value<K, E>(
    key: K,
    value: f64,
    ok: bool,
    why: &'static str,
    invalid: impl FnOnce(K, f64, &'static str) -> E,
) -> Result<(), E> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(invalid(key, value, why))
    }
}

/// The cap on a text file a person writes (a config, an oscillator preset, a scenario):
/// 1 MiB, a thousand times the largest shipped one.
pub const MAX_TEXT_FILE_BYTES: u64 = 1 << 20;

/// Read a UTF-8 text file of at most `max_bytes`, reading no more than one byte past the
/// cap: a device such as /dev/zero or a huge file fails at once (`InvalidData`, "larger
/// than the N-byte limit") instead of filling the memory.
pub fn read_text_capped(path: &std::path::Path, max_bytes: u64) -> std::io::Result<String> {
    use std::io::Read;
    let file = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    file.take(max_bytes.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("larger than the {max_bytes}-byte limit for this file"),
        ));
    }
    String::from_utf8(bytes).map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "not UTF-8 text"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capped_reads_stop_at_the_cap() {
        let dir = std::env::temp_dir().join(format!("coastnav-check-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let small = dir.join("small.toml");
        std::fs::write(&small, "a = 1\n").unwrap();
        assert_eq!(read_text_capped(&small, 6).unwrap(), "a = 1\n");
        let e = read_text_capped(&small, 5).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("larger than the 5-byte limit"), "{e}");
        if std::path::Path::new("/dev/zero").exists() {
            let e = read_text_capped(std::path::Path::new("/dev/zero"), MAX_TEXT_FILE_BYTES).unwrap_err();
            assert!(e.to_string().contains("larger than the 1048576-byte limit"), "{e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
