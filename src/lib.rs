//! The library of the `coastnav` program: the configuration file composed of
//! each crate's sections, and the offline tools (`report`, `calibrate`,
//! `availability`); the command line itself is the binary's (`src/cli`). The numeric core is `coastnav-core`, the simulator
//! `coastnav-sim`, the daemon `coastnav-daemon`.

pub mod availability;
pub mod calibrate;
pub mod config;
pub mod plot;
pub mod report;
