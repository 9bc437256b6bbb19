#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| twin_fuzz::mvn(data));
