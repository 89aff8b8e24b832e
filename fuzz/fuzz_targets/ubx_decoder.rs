//! UBX bytes, in arbitrary chunks, through the streaming decoder.
#![no_main]

use coastnav_core::ingest::ubx::UbxDecoder;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut decoder = UbxDecoder::new();
    let mut events = Vec::new();
    // the first byte chooses the chunk size, so frames are cut everywhere
    let (chunk, bytes) = data
        .split_first()
        .map_or((1, data), |(c, rest)| (usize::from(*c) + 1, rest));
    for piece in bytes.chunks(chunk) {
        decoder.push(piece, &mut events);
        events.clear();
    }
    decoder.finish(&mut events);
});
