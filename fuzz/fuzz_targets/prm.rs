#![no_main]
//! `spacewarp_mesh::fuzz::prm` on any bytes.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| spacewarp_mesh::fuzz::prm(data));
