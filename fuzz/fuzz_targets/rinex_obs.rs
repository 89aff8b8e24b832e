//! RINEX observation text (2.x/3.x, CRINEX, gzip) through the reader.
#![no_main]

use std::io::Cursor;

use coastnav_core::ingest::rinex::obs::ObsReader;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(reader) = ObsReader::from_reader(Box::new(Cursor::new(data.to_vec())), "fuzz") {
        for epoch in reader.take(10_000) {
            if epoch.is_err() {
                break;
            }
        }
    }
});
