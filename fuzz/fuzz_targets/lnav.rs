//! LNAV subframes (ten 30-bit words, as u-blox RXM-SFRBX carries them) into
//! the decoder, with an arbitrary PRN and reference week.
#![no_main]

use arbitrary::Arbitrary;
use coastnav_core::gnss::lnav::LnavDecoder;
use libfuzzer_sys::fuzz_target;

#[derive(Debug, Arbitrary)]
struct Frames {
    week: u16,
    subframes: Vec<(u8, [u32; 10])>,
}

fuzz_target!(|input: Frames| {
    let mut decoder = LnavDecoder::new();
    for (prn, words) in input.subframes.iter().take(200) {
        let _ = decoder.push(prn % 40, words, u32::from(input.week));
    }
});
