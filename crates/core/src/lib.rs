//! coastnav-core: GPS L1 C/A positioning with a clock-aided filter and RAIM,
//! pure and synchronous. Sources (`ingest`) turn bytes into
//! [`obs::IngestEvent`]s; the [`session::Session`] orders them into epochs for
//! the [`engine::Engine`], whose outcome [`schema`] renders as the native JSON
//! line. Nothing here does I/O beyond reading the files it is handed, spawns a
//! thread or knows of a runtime: live, replay and simulation share it.

pub mod check;
pub mod config;
pub mod engine;
pub mod exclusion;
pub mod gnss;
pub mod ingest;
pub mod integrity;
pub mod nav;
pub mod obs;
pub mod replay;
pub mod schema;
pub mod session;
pub mod ubx;
