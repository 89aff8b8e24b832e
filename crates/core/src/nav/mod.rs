//! Navigation solvers: the measurement model and the snapshot weighted least squares.

pub mod allan;
pub mod clock;
pub mod filter;
pub mod measurement;
pub mod noise;
pub mod oscillator;
pub mod smoothing;
pub mod wls;
