//! Simulation of the truth that the navigation filter is tested against.

pub mod clock;
pub mod constellation;
pub mod generate;
pub mod scenario;
pub mod truth;
pub mod ubx_writer;
