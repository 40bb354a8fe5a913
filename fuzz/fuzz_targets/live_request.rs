#![no_main]
// Body in fuzz/bodies.rs (shared with the stable replay of the kept inputs).
#[path = "../bodies.rs"]
mod bodies;
libfuzzer_sys::fuzz_target!(|data: &[u8]| bodies::live_request(data));
