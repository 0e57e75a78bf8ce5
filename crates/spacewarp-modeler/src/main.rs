//! `spacewarp-modeler [MESH|SESSION]`: the gesture modeler's window, and its
//! replay benchmark (`--replay SESSION.toml --bench`).

#[cfg(not(target_arch = "wasm32"))]
fn main() -> std::process::ExitCode {
    native::main()
}

/// In a web page: the modeler on the page's canvas (`web/build.sh` builds it).
#[cfg(target_arch = "wasm32")]
fn main() {
    spacewarp_modeler::web::start();
}

#[cfg(not(target_arch = "wasm32"))]
mod native {
    use clap::Parser;
    use spacewarp_modeler::{app, replay, App, Options};
    use std::path::PathBuf;
    use std::process::ExitCode;

    /// Model shapes by gestures: sweepers and swirling-sweepers on the adaptive surface.
    ///
    /// Mouse: left-drag on the shape uses the tool (Ctrl: grab along the normal,
    /// scale shrinks); left-drag beside it or right-drag orbits; middle-drag or
    /// Shift+right-drag pans; the wheel or a pinch zooms.
    /// Keys: G R S P pick grab, rotate, scale, pull; X Y Z toggle mirror planes;
    /// F frames all (hold F and move: radius; Shift: strength); [ ] radius;
    /// W wireframe; O orthographic; Ctrl-Z undo; Ctrl-Shift-Z redo; Ctrl-S save.
    #[derive(Parser, Debug)]
    #[command(name = "spacewarp-modeler", version)]
    struct Cli {
        /// A mesh (.obj .ply .stl .off .glb) or a saved session (.toml) to open; default: a sphere.
        file: Option<PathBuf>,
        /// The icosphere level of the start sphere (1–7; default 5, or in the
        /// window the level last set there).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=7))]
        level: Option<u32>,
        /// Replay a session's gestures frame by frame without a window.
        #[arg(long, value_name = "SESSION")]
        replay: Option<PathBuf>,
        /// With --replay: print p50 / p95 / max frame times as JSON.
        #[arg(long, requires = "replay")]
        bench: bool,
        /// With --replay: write the replayed mesh here.
        #[arg(short, long, requires = "replay")]
        output: Option<PathBuf>,
        /// Write a scripted session (gestures on a unit sphere: the icosphere at
        /// --level, or FILE; each tool in turn, about 5 % of the surface under the
        /// tool) to this file, then exit.
        #[arg(long, value_name = "SESSION")]
        script: Option<PathBuf>,
        /// With --script: the number of gestures.
        #[arg(long, default_value_t = 50)]
        gestures: usize,
        /// With --script: the tool's radius (its influence reaches 2.25 times
        /// that; 0.2 covers 5 % of the unit sphere). Scale it by the square
        /// root of the vertex count's ratio to touch as many vertices on a
        /// finer sphere: 0.05 on 655 362 vertices touches what 0.2 does on 40 962.
        #[arg(long, default_value_t = 0.2, value_name = "R", value_parser = tool_radius)]
        tool_radius: f64,
        /// Orbit the camera for this many frames in the window, print the frame rate
        /// as JSON and close (the viewport's benchmark; open a large mesh with it).
        #[arg(long, value_name = "FRAMES")]
        orbit_bench: Option<u32>,
        /// The recovery file, written after every gesture (default: under
        /// $XDG_STATE_HOME or ~/.local/state, or $SPACEWARP_MODELER_RECOVERY).
        #[arg(long)]
        recovery: Option<PathBuf>,
        /// The settings file, read at start and written at exit: the tool,
        /// the view's switches, new spheres' level and detail (default:
        /// under $XDG_CONFIG_HOME or ~/.config, or $SPACEWARP_MODELER_SETTINGS).
        #[arg(long, value_name = "FILE")]
        settings: Option<PathBuf>,
    }

    fn tool_radius(s: &str) -> Result<f64, String> {
        match s.parse::<f64>() {
            Ok(r) if r > 0.0 && r <= 1.0 => Ok(r),
            Ok(r) => Err(format!("{r} is not in (0, 1] (the unit sphere's radius)")),
            Err(e) => Err(e.to_string()),
        }
    }

    pub fn main() -> ExitCode {
        let cli = Cli::parse();
        if let Some(path) = &cli.script {
            let start = match &cli.file {
                Some(mesh) => spacewarp_modeler::Session::open_mesh(mesh, true),
                None => spacewarp_modeler::Session::sphere(cli.level.unwrap_or(5), true),
            };
            let scripted = start.and_then(|s| replay::scripted_on(s, cli.gestures, 12, false, 1, cli.tool_radius));
            return match scripted.and_then(|mut s| s.save(path)) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => fail(&e.to_string()),
            };
        }
        if let Some(path) = &cli.replay {
            let recovery = cli.recovery.clone();
            let result = replay::replay(path, |s| {
                if let Some(r) = &recovery {
                    let _ = s.autosave(r);
                }
            });
            return match result {
                Ok((session, report)) => {
                    if let Some(out) = &cli.output {
                        if let Err(e) = session.export(out) {
                            return fail(&e.to_string());
                        }
                    }
                    if cli.bench {
                        match serde_json::to_string_pretty(&report) {
                            Ok(j) => println!("{j}"),
                            Err(e) => return fail(&e.to_string()),
                        }
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => fail(&e.to_string()),
            };
        }
        let options = Options {
            open: cli.file,
            recovery: cli.recovery.or_else(app::default_recovery),
            settings: cli.settings.or_else(app::default_settings_file),
            level: cli.level.unwrap_or(0),
            orbit_frames: cli.orbit_bench,
        };
        let native = eframe::NativeOptions {
            viewport: eframe::egui::ViewportBuilder::default()
                .with_inner_size([1280.0, 800.0])
                .with_title("spacewarp-modeler"),
            ..Default::default()
        };
        match eframe::run_native("spacewarp-modeler", native, Box::new(|cc| Ok(Box::new(App::new(cc, options))))) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("spacewarp-modeler: cannot open a window: {e}");
                ExitCode::from(1)
            }
        }
    }

    fn fail(message: &str) -> ExitCode {
        eprintln!("spacewarp-modeler: {message}");
        ExitCode::from(2)
    }
}
