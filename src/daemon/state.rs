//! The thermal state across restarts: read once at start (cooled by the time parked), written
//! every few seconds while running and once more at shutdown.
//!
//! A logger that loses power comes back with the engine still warm; starting the model cold
//! would over-predict fuel for the next quarter of an hour. The file format and the atomic
//! write are [`crate::persist`]'s; this file only schedules them. Saving runs on a blocking
//! thread fed by a one-slot channel, so a slow card never delays a step: if a save is still
//! still waiting when the next is due, that offer is skipped (the next one a few seconds later
//! goes through); the last state at shutdown is always written.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use tokio::sync::mpsc;

use crate::daemon::health::{inc, DaemonHealth};
use crate::model::thermal::ThermalState;
use crate::model::Vehicle;
use crate::persist::{self, SavedState};

/// The start state from the file at `path`, soaked to `now_unix_s`; `None` (and a log line
/// saying why) when there is no usable file.
pub fn load_start(path: &Path, vehicle: &Vehicle, now_unix_s: f64) -> Option<ThermalState> {
    match persist::load(path) {
        Ok(Some(saved)) => {
            let s = saved.start_state(&vehicle.thermal, now_unix_s, None);
            let Some(parked_s) = saved.parked_s(now_unix_s) else {
                tracing::warn!(
                    path = %path.display(),
                    saved_unix_s = format_args!("{:.0}", saved.saved_unix_s),
                    now_unix_s = format_args!("{now_unix_s:.0}"),
                    "the clock reads before the saved thermal state's time (no real-time clock, or set back): the time parked is unknown, taken as a long soak (every node at ambient)"
                );
                return Some(s);
            };
            tracing::info!(
                path = %path.display(),
                parked_s = format_args!("{parked_s:.0}"),
                coolant_c = format_args!("{:.1}", s.coolant_c),
                oil_c = format_args!("{:.1}", s.oil_c),
                catalyst_c = format_args!("{:.1}", s.catalyst_c),
                trans_oil_c = format_args!("{:.1}", s.trans_oil_c),
                "thermal state restored (soaked for the time parked)"
            );
            Some(s)
        }
        Ok(None) => {
            tracing::info!(path = %path.display(), "no saved thermal state yet: a cold start");
            None
        }
        Err(e) => {
            tracing::warn!("{e}");
            None
        }
    }
}

/// The saver: owns the path, writes what the ticker offers.
pub struct StateSaver {
    path: PathBuf,
    rx: mpsc::Receiver<SavedState>,
    health: Arc<DaemonHealth>,
}

impl StateSaver {
    /// A saver for `path` and the sender the ticker offers states on (one slot).
    pub fn new(path: PathBuf, health: Arc<DaemonHealth>) -> (StateSaver, mpsc::Sender<SavedState>) {
        let (tx, rx) = mpsc::channel(1);
        (StateSaver { path, rx, health }, tx)
    }

    /// Runs on a blocking thread until the ticker drops its sender (after offering the last
    /// state at shutdown).
    pub fn run(mut self) {
        let mut failing = false;
        while let Some(s) = self.rx.blocking_recv() {
            match persist::save(&self.path, &s) {
                Ok(()) if failing => {
                    failing = false;
                    tracing::info!(path = %self.path.display(), "thermal state saved again");
                }
                Ok(()) => {}
                Err(e) => {
                    inc(&self.health.state_save_errors);
                    if !failing {
                        failing = true;
                        tracing::error!(path = %self.path.display(), error = %e, "cannot save the thermal state");
                    }
                }
            }
        }
    }
}
