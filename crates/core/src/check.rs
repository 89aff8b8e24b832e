//! The one rule every number read from a file obeys: finite, and inside its
//! range; the error names the key. Shared by every file format's checks (the
//! config sections, oscillator presets, scenarios) so none can forget NaN.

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
