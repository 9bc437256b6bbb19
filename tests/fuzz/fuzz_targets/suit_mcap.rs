#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| twin_fuzz::suit_mcap(data));
