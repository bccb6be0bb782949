#![no_main]
//! Arbitrary bytes through crashmc_core::contract::crush (the §10 contract).
libfuzzer_sys::fuzz_target!(|data: &[u8]| crashmc_core::contract::crush(data));
