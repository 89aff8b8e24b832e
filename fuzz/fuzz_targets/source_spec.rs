//! `--source` and `--nmea-out` specifications through their parsers.
#![no_main]

use coastnav_daemon::serve::nmea_out::NmeaOutSpec;
use coastnav_daemon::source::SourceSpec;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = text.parse::<SourceSpec>();
    let _ = text.parse::<NmeaOutSpec>();
});
