//! The `coastnav` program: the command line, the configuration file composed
//! of each crate's sections, and the offline tools (`report`, `calibrate`,
//! `availability`). The numeric core is `coastnav-core`, the simulator
//! `coastnav-sim`, the daemon `coastnav-daemon`.

pub mod availability;
pub mod calibrate;
pub mod cli;
pub mod config;
pub mod report;
