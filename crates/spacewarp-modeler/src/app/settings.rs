//! The settings: what the user set and expects to find again — the tool,
//! the view's switches, the shape of new spheres, the recipe panel shown.
//! Read at start from a TOML file and written at exit (atomically); the
//! rest of the window's state lives only while the window does.
//!
//! A file that cannot be read or parsed leaves the defaults and an error in
//! the status bar that names the file (and the line); a value out of range
//! is brought back into it (a radius or strength not finite and positive,
//! a level outside 1–7, a detail outside 0.3–3).

use crate::gesture::Brush;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What the user set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// The tool's settings (its radius in world units is fitted to each
    /// mesh opened; one in screen pixels, [`Self::screen_radius`], is kept).
    pub brush: Brush,
    /// The tool's radius in screen pixels (converted to world units where the
    /// cursor meets the surface), instead of world units.
    pub screen_radius: Option<f64>,
    /// Draw the mesh's edges.
    pub wireframe: bool,
    /// Draw the ground grid and axes.
    pub grid: bool,
    /// The adaptive surface for new sessions.
    pub adaptive: bool,
    /// L_max for new sessions, relative to the default (1.5 × the mean edge).
    pub detail: f64,
    /// The icosphere level of a new sphere.
    pub level: u32,
    /// Show the recipe panel.
    pub recipe_panel: bool,
    /// The surface's material and shading.
    pub shading: crate::viewport::Shading,
    /// What a pen's pressure scales.
    pub pressure: Pressure,
}

/// What a pen's (or a finger's) pressure scales, where the device reports one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pressure {
    /// Nothing.
    Off,
    /// The tool's radius.
    Radius,
    /// The strength (λ).
    #[default]
    Strength,
    /// Both.
    Both,
}

impl Pressure {
    /// Every choice, in the menu's order.
    pub const ALL: [Pressure; 4] = [Pressure::Off, Pressure::Radius, Pressure::Strength, Pressure::Both];

    /// The menu's name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Radius => "radius",
            Self::Strength => "strength",
            Self::Both => "radius and strength",
        }
    }

    /// Whether the pressure scales the radius.
    #[must_use]
    pub fn radius(self) -> bool {
        matches!(self, Self::Radius | Self::Both)
    }

    /// Whether the pressure scales the strength.
    #[must_use]
    pub fn strength(self) -> bool {
        matches!(self, Self::Strength | Self::Both)
    }
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            brush: Brush::default(),
            screen_radius: None,
            wireframe: false,
            grid: true,
            adaptive: true,
            detail: 1.0,
            level: 5,
            recipe_panel: false,
            shading: crate::viewport::Shading::default(),
            pressure: Pressure::default(),
        }
    }
}

/// The default settings file: `$XDG_CONFIG_HOME/spacewarp-modeler/settings.toml`
/// (else under `~/.config`), or `SPACEWARP_MODELER_SETTINGS`.
#[must_use]
pub fn default_settings_file() -> Option<PathBuf> {
    super::user_file("SPACEWARP_MODELER_SETTINGS", "XDG_CONFIG_HOME", ".config", "settings.toml")
}

impl Settings {
    /// The settings of `path`, and the problem with it if it has one (the
    /// defaults then). A missing file is no problem: the defaults.
    #[must_use]
    pub fn read(path: &Path) -> (Self, Option<String>) {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return (Self::default(), None),
            Err(e) => return (Self::default(), Some(format!("{}: cannot read the settings: {e}", path.display()))),
        };
        match toml::from_str::<Self>(&text) {
            Ok(s) => (s.in_range(), None),
            Err(e) => {
                (Self::default(), Some(format!("{}: settings ignored: {}", path.display(), e.to_string().trim())))
            }
        }
    }

    /// Writes the settings to `path` (atomically, its folder made if need be).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write(&self, path: &Path) -> Result<(), String> {
        let text = toml::to_string(self).map_err(|e| e.to_string())?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        spacewarp_mesh::io::write_atomic(path, text.as_bytes()).map_err(|e| e.to_string())
    }

    /// The settings with every value in its range (the default where one is not finite).
    #[must_use]
    pub fn in_range(mut self) -> Self {
        let d = Self::default();
        let positive = |v: f64, default: f64| if v.is_finite() && v > 0.0 { v } else { default };
        self.brush.radius = positive(self.brush.radius, d.brush.radius);
        self.brush.strength = positive(self.brush.strength, d.brush.strength).clamp(0.05, 8.0);
        self.brush.flatten = positive(self.brush.flatten, d.brush.flatten).clamp(0.2, 3.0);
        self.screen_radius = self.screen_radius.map(|px| positive(px, 40.0).clamp(2.0, 2000.0));
        self.detail = positive(self.detail, d.detail).clamp(0.3, 3.0);
        self.level = self.level.clamp(1, 7);
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_written_are_read_back_and_bad_files_keep_the_defaults() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("deep/settings.toml");
        assert_eq!(Settings::read(&path), (Settings::default(), None), "a missing file: the defaults");
        let mut s =
            Settings { wireframe: true, level: 3, detail: 2.0, screen_radius: Some(60.0), ..Settings::default() };
        s.brush.radius = 0.5;
        s.brush.mirror = [true, false, true];
        s.write(&path).unwrap();
        assert_eq!(Settings::read(&path), (s.clone(), None));

        std::fs::write(&path, "wireframe = true\nlevel = \"five\"\n").unwrap();
        let (read, problem) = Settings::read(&path);
        assert_eq!(read, Settings::default());
        let problem = problem.unwrap();
        assert!(problem.contains("settings.toml") && problem.contains("line 2"), "{problem}");

        std::fs::write(&path, "level = 40\ndetail = -1.0\n[brush]\nkind = \"Rotate\"\nellipsoid = false\nflatten = 0.5\nradius = -2.0\nstrength = 100.0\nmirror = [false, false, false]\n").unwrap();
        let (read, problem) = Settings::read(&path);
        assert!(problem.is_none(), "{problem:?}");
        assert_eq!((read.level, read.detail, read.brush.radius, read.brush.strength), (7, 1.0, 0.25, 8.0));
    }
}
