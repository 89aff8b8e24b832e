//! Navigation solvers: the measurement model, the snapshot weighted least squares
//! and the Doppler velocity.

pub mod allan;
pub mod clock;
pub mod correlation;
pub mod filter;
pub mod iono_field;
pub mod iono_free;
pub mod measurement;
pub mod noise;
pub mod oscillator;
pub mod signal_bias;
pub mod smoothing;
pub mod velocity;
pub mod wls;
