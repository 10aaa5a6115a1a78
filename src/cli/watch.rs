//! `fueltwin watch`: the terminal view of live residuals, from the daemon's socket or from a
//! file replayed at real time (or faster) with no daemon.

use std::path::PathBuf;

use crate::replay::ReplayOptions;
use crate::signals::default_stale_after_s;
use crate::watch::markers::{replay_markers_path, SOCKET_MARKERS};
use crate::watch::source::{Backoff, SourceSpec, DEFAULT_SOCKET};
use crate::watch::AppConfig;

/// `fueltwin watch`: where the estimates come from and where marks go.
#[derive(Debug, clap::Args)]
pub struct WatchArgs {
    /// The daemon's estimate socket, JSON lines [default: /run/fueltwin/estimates.sock].
    #[arg(long, value_name = "PATH", conflicts_with = "replay")]
    pub socket: Option<PathBuf>,
    /// Replay a CSV file (or candump log) through the estimator instead of reading the daemon;
    /// `-` reads it from standard input.
    #[arg(long, value_name = "FILE")]
    pub replay: Option<PathBuf>,
    /// Replay speed, times real time.
    #[arg(long, value_name = "X", default_value_t = 1.0, value_parser = parse_speed)]
    pub speed: f64,
    /// Vehicle file or name for --replay (config/vehicles/NAME.toml).
    #[arg(long, requires = "replay")]
    pub vehicle: Option<String>,
    /// Column map for a non-canonical CSV with --replay (config/inputs/NAME.toml, e.g. anl-d3).
    #[arg(long, requires = "replay")]
    pub inputs: Option<String>,
    /// Where `m` writes marks [default: FILE.markers.csv beside the replayed file, or
    /// ./fueltwin-markers.csv for the socket].
    #[arg(long, value_name = "PATH")]
    pub markers: Option<PathBuf>,
}

fn parse_speed(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!(
            "`{s}` is not a speed: give a number above 0 (1 = real time, 10 = ten times faster)"
        )),
    }
}

/// Runs `watch`. Files are read and checked before the screen takes over the terminal, so a
/// wrong path is an ordinary error message.
pub fn run(a: &WatchArgs) -> anyhow::Result<()> {
    if a.replay.is_none() && a.speed != 1.0 {
        return Err(crate::cli::exit::usage(
            "--speed only applies to --replay: the daemon runs at real time",
        ));
    }
    let stale_after_s = default_stale_after_s();
    let cfg = match &a.replay {
        Some(file) => {
            // `-` reads the whole file from standard input first; the terminal view then reads
            // keys from the terminal itself.
            let (vehicle, reader) = crate::cli::load::setup(
                a.vehicle.as_deref(),
                a.inputs.as_deref(),
                &crate::cli::input_args::CanInputArgs::default(),
            )?;
            let trace = crate::cli::load::trace(file, &reader, &vehicle)?;
            if trace.span().is_none() {
                return Err(crate::cli::exit::data(format!(
                    "{}: nothing usable: no vehicle speed samples to replay",
                    file.display()
                )));
            }
            AppConfig {
                label: format!("{} · {}", crate::cli::io::name(file, true), vehicle.name),
                markers: a.markers.clone().unwrap_or_else(|| {
                    if crate::cli::io::is_stdio(file) {
                        PathBuf::from(SOCKET_MARKERS)
                    } else {
                        replay_markers_path(file)
                    }
                }),
                source: SourceSpec::Replay {
                    trace: Box::new(trace),
                    vehicle: Box::new(vehicle),
                    opts: ReplayOptions {
                        stale_after_s,
                        ..Default::default()
                    },
                    speed: a.speed,
                },
                stale_after_s,
            }
        }
        None => {
            let path = a
                .socket
                .clone()
                .unwrap_or_else(|| PathBuf::from(DEFAULT_SOCKET));
            AppConfig {
                label: format!("socket {}", path.display()),
                markers: a
                    .markers
                    .clone()
                    .unwrap_or_else(|| PathBuf::from(SOCKET_MARKERS)),
                source: SourceSpec::Socket {
                    path,
                    backoff: Backoff::default(),
                },
                stale_after_s,
            }
        }
    };
    crate::watch::run(cfg)
}
