//! RINEX navigation text through the reader; every ephemeris it yields into the
//! store, and the ones the store selects evaluated at their own reference time
//! (satellite state at transmit, as the engine does).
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
    let times: Vec<_> = nav.ephemerides.iter().map(|e| (e.prn, e.toe())).collect();
    for e in nav.ephemerides {
        store.insert(e);
    }
    for (prn, t) in times.into_iter().take(64) {
        if let Ok(eph) = store.select(prn, &t) {
            let _ = eph.state_at_transmit(&t, 2.2e7);
        }
    }
});
