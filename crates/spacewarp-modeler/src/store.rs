//! Where the recovery file lives: on disk natively (written atomically), and
//! in the browser in the page's `localStorage` under the file's name, so
//! that a tab closed or crashed mid-session keeps its work for the next visit.

use std::path::Path;

/// The text stored at `path`, if any.
#[cfg(not(target_arch = "wasm32"))]
#[must_use]
pub fn read(path: &Path) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

/// Stores `text` at `path` (its folder made if needed), atomically.
///
/// # Errors
/// The file cannot be written (named).
#[cfg(not(target_arch = "wasm32"))]
pub fn write(path: &Path, text: &str) -> Result<(), String> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    spacewarp_mesh::io::write_atomic(path, text.as_bytes()).map_err(|e| e.to_string())
}

/// Removes what is stored at `path` (nothing there is no error).
#[cfg(not(target_arch = "wasm32"))]
pub fn remove(path: &Path) {
    let _ = std::fs::remove_file(path);
}

#[cfg(target_arch = "wasm32")]
fn storage() -> Option<web_sys::Storage> {
    web_sys::window()?.local_storage().ok()?
}

#[cfg(target_arch = "wasm32")]
fn key(path: &Path) -> String {
    format!("spacewarp-modeler:{}", path.display())
}

/// The text stored at `path`, if any.
#[cfg(target_arch = "wasm32")]
#[must_use]
pub fn read(path: &Path) -> Option<String> {
    storage()?.get_item(&key(path)).ok()?
}

/// Stores `text` at `path`.
///
/// # Errors
/// The browser keeps no storage for the page, or refuses the text (full).
#[cfg(target_arch = "wasm32")]
pub fn write(path: &Path, text: &str) -> Result<(), String> {
    let key = key(path);
    let storage = storage().ok_or_else(|| format!("{key}: this browser keeps no local storage for the page"))?;
    storage.set_item(&key, text).map_err(|_| {
        format!("{key}: the browser's storage refused {} KB (full?); save the session to keep it", text.len() / 1024)
    })
}

/// Removes what is stored at `path`.
#[cfg(target_arch = "wasm32")]
pub fn remove(path: &Path) {
    if let Some(s) = storage() {
        let _ = s.remove_item(&key(path));
    }
}
