//! Vehicles, column maps and daemon configurations as the commands name them: the catalogue
//! ([`crate::catalogue`]) for the first two, and the configuration file with its exit status.

use std::path::Path;

pub use crate::catalogue::{column_map, vehicle, vehicle_text, DEFAULT_VEHICLE};
use crate::cli::exit;

/// A daemon configuration (signal map) from a file: a missing or unreadable file is an I/O
/// failure (4), a broken one a configuration error (2).
pub fn config(path: &Path) -> anyhow::Result<crate::daemon::config::Config> {
    if let Err(e) = std::fs::metadata(path) {
        return Err(exit::io(format!(
            "cannot read the configuration {}: {e}",
            path.display()
        )));
    }
    crate::daemon::config::Config::load(path).map_err(|e| exit::usage(e.to_string()))
}
