//! GNSS science shared by every source and solver: time scales, geodesy,
//! broadcast ephemeris, the LNAV message and the propagation corrections.

pub mod beidou;
pub mod constants;
pub mod corrections;
pub mod ephemeris;
pub mod galileo;
pub mod geodesy;
pub mod geoid;
pub mod glonass;
pub mod kepler;
pub mod leap;
pub mod lnav;
pub mod sat_id;
pub mod signal;
pub mod store;
pub mod time;
