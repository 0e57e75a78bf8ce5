//! spacewarp-modeler: shapes modeled by gestures, starting from a sphere,
//! with the survey's foldover-free tools (Angelidis & Singh, §2.5.6–§2.5.7,
//! §3): sweepers that grab, rotate and scale, swirling-sweepers that pull
//! while preserving volume, Decaudin's inflation and the Twister (§2.1.3,
//! §2.1.5), on the adaptive surface (§3.2).
//!
//! The session is a recipe: its `[start]`, its `[adaptive]` table and one
//! `compose` entry per gesture (one child per frame of the drag).
//! `spacewarp apply SESSION.toml -o out.obj` replays it bit for bit.
//!
//! Layers: [`session`] (with its [`checkpoint`]s), [`gesture`], [`undo`], [`camera`] and [`pick`] know
//! nothing of the window; [`app`] turns mouse and keys into their calls and
//! [`viewport`] draws on wgpu what [`display`] keeps by slot (a frame
//! sends the GPU what it changed). [`replay`] runs a session's frames without a
//! window, for the benchmark; [`store`] keeps the recovery file (on disk, or in
//! the browser's storage); `web` (on `wasm32` only) is the browser's
//! front end. Written by hand here: the gesture mapping, the
//! undo differences and the turntable camera (what the modeler is about);
//! everything else is egui, eframe and wgpu.

pub mod app;
pub mod camera;
pub mod checkpoint;
pub mod display;
pub mod files;
pub mod gesture;
pub mod pick;
pub mod replay;
pub mod session;
pub mod store;
pub mod undo;
pub mod viewport;
#[cfg(target_arch = "wasm32")]
pub mod web;

pub use app::{App, Options};
pub use session::Session;
