#![no_main]
//! The LAS/LAZ reader, whole and streamed, on any bytes (see `spacewarp_mesh::fuzz::mesh`).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| spacewarp_mesh::fuzz::mesh(spacewarp_mesh::io::Format::Las, data));
