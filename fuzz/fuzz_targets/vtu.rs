#![no_main]
//! The .vtu volume-mesh reader on any bytes (see `spacewarp_mesh::fuzz::volume`).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| spacewarp_mesh::fuzz::volume(spacewarp_mesh::volume::VolumeFormat::Vtu, data));
