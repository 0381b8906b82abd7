//! Fuzz the RTDE decoders with libFuzzer (nightly, `cargo fuzz run decode`): the properties
//! live in `rtde/tests/support/decode_properties.rs`, which the stable seeded mutation test in
//! CI (`rtde/tests/decode_fuzz.rs`) checks too.

#![no_main]

#[path = "../../rtde/tests/support/decode_properties.rs"]
mod decode_properties;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    decode_properties::check(data);
});
