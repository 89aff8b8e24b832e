//! RINEX observations + navigation -> session -> engine -> lines: the replay
//! path. The input is split at the first NUL into the nav and the obs text.
#![no_main]

use std::io::Cursor;

use coastnav_core::engine::Engine;
use coastnav_core::gnss::ephemeris::NavStore;
use coastnav_core::ingest::rinex::nav::parse_nav;
use coastnav_core::ingest::rinex::obs::ObsReader;
use coastnav_core::nav::filter::FilterConfig;
use coastnav_core::obs::IngestEvent;
use coastnav_core::schema;
use coastnav_core::session::Session;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let split = data.iter().position(|&b| b == 0).unwrap_or(data.len());
    let (nav_text, obs_text) = (&data[..split], data.get(split + 1..).unwrap_or_default());
    let mut store = NavStore::new();
    if let Ok(nav) = parse_nav(Box::new(Cursor::new(nav_text.to_vec())), "fuzz.nav") {
        for e in nav.ephemerides {
            store.insert(e);
        }
        store.iono = nav.iono;
        store.utc = nav.utc;
    }
    let Ok(reader) = ObsReader::from_reader(Box::new(Cursor::new(obs_text.to_vec())), "fuzz.obs") else {
        return;
    };
    let engine = Engine::from_config(Default::default(), &FilterConfig::default()).expect("default engine");
    let mut session = Session::new(engine, store);
    let mut solutions = Vec::new();
    for epoch in reader.take(2_000) {
        let Ok(epoch) = epoch else { break };
        session.push_into(IngestEvent::Observations(epoch), &mut solutions);
        for s in solutions.drain(..) {
            let _ = schema::to_string(&s.outcome, s.leap_s, None);
        }
    }
});
