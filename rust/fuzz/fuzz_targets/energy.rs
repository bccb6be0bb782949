#![no_main]
//! Arbitrary bytes through crashmc_core::contract::energy (the §10 contract).
libfuzzer_sys::fuzz_target!(|data: &[u8]| crashmc_core::contract::energy(data));
