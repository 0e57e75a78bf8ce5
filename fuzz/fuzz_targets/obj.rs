#![no_main]
//! The OBJ reader on any bytes (see `spacewarp_mesh::fuzz::mesh`).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| spacewarp_mesh::fuzz::mesh(spacewarp_mesh::io::Format::Obj, data));
