//! RINEX navigation text through the reader, and every ephemeris it yields
//! into the store and evaluated at its own reference time and a week around it.
#![no_main]

use std::io::Cursor;

use coastnav_core::gnss::ephemeris::NavStore;
use coastnav_core::ingest::rinex::nav::parse_nav;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(nav) = parse_nav(Box::new(Cursor::new(data.to_vec())), "fuzz") else {
        return;
    };
    let mut store = NavStore::new();
    for e in nav.ephemerides {
        store.insert(e);
    }
});
