//! Sources of observations and navigation data. Each produces [`crate::obs::IngestEvent`]s.

pub mod gzip;
pub mod rinex;
pub mod source;
pub mod ubx;
