#![no_main]
//! `spacewarp_mesh::fuzz::recipe` on any bytes.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| spacewarp_mesh::fuzz::recipe(data));
