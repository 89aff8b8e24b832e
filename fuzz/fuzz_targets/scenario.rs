//! Scenarios, structure-aware: the shipped example with numeric keys replaced
//! by extreme values (NaN, infinities, 0, denormals, 1e308, huge biases...), so
//! that validation, not luck, meets them. Valid short scenarios are simulated.
#![no_main]

use std::path::Path;

use arbitrary::Arbitrary;
use coastnav_sim::generate::simulate;
use coastnav_sim::scenario::Scenario;
use libfuzzer_sys::fuzz_target;

const EXAMPLE: &str = include_str!("../../config/scenarios/example.toml");

#[derive(Debug, Arbitrary)]
enum Number {
    Nan,
    Inf,
    NegInf,
    Zero,
    NegZero,
    Tiny,
    Huge,
    NegHuge,
    Big(u8),
    Bits(u64),
    Int(i64),
}

impl Number {
    fn value(&self) -> f64 {
        match self {
            Number::Nan => f64::NAN,
            Number::Inf => f64::INFINITY,
            Number::NegInf => f64::NEG_INFINITY,
            Number::Zero => 0.0,
            Number::NegZero => -0.0,
            Number::Tiny => 5e-324,
            Number::Huge => 1e308,
            Number::NegHuge => -1e308,
            Number::Big(e) => 10f64.powi(i32::from(*e % 60)) * if e % 2 == 0 { 1.0 } else { -1.0 },
            Number::Bits(b) => f64::from_bits(*b),
            Number::Int(i) => *i as f64,
        }
    }
}

#[derive(Debug, Arbitrary)]
struct Edit {
    leaf: u16,
    number: Number,
    as_integer: bool,
}

/// Numeric leaves of a TOML tree, in a fixed order.
fn count(v: &toml::Value) -> usize {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => 1,
        toml::Value::Array(a) => a.iter().map(count).sum(),
        toml::Value::Table(t) => t.values().map(count).sum(),
        _ => 0,
    }
}

/// Replace numeric leaf number `*k` (counting down) by `new`.
fn replace(v: &mut toml::Value, k: &mut usize, new: &toml::Value) -> bool {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => {
            if *k == 0 {
                *v = new.clone();
                return true;
            }
            *k -= 1;
            false
        }
        toml::Value::Array(a) => a.iter_mut().any(|x| replace(x, k, new)),
        toml::Value::Table(t) => t.iter_mut().any(|(_, x)| replace(x, k, new)),
        _ => false,
    }
}

fuzz_target!(|edits: Vec<Edit>| {
    let mut tree: toml::Value = toml::from_str(EXAMPLE).expect("example parses");
    for e in edits.iter().take(8) {
        let x = e.number.value();
        let new = if e.as_integer && x.is_finite() && x.abs() < 9e18 {
            toml::Value::Integer(x as i64)
        } else {
            toml::Value::Float(x)
        };
        let mut k = usize::from(e.leaf) % count(&tree);
        replace(&mut tree, &mut k, &new);
    }
    let Ok(text) = toml::to_string(&tree) else { return };
    let Ok(scenario) = toml::from_str::<Scenario>(&text) else {
        return;
    };
    if scenario.validate().is_err() {
        return;
    }
    // a short valid scenario must simulate without panic, hang or explosion
    if scenario.epochs() <= 30 && scenario.duration_s <= 60.0 {
        let _ = simulate(&scenario, Path::new("."));
    }
});
