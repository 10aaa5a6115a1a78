//! `fueltwin replay`: the estimator over files, a summary per file and in total on the
//! terminal, the stream and the summary JSON on request.
//!
//! Several files: each is replayed on its own (a fresh estimator, its own summary block and
//! its own entry in the JSON's `files`); a file that cannot be read or holds nothing usable is
//! reported as an error when it is met and the rest go on; the command then exits with the
//! status of the first such failure. When the stream or the JSON goes to standard output
//! (`-`), the human summary goes to standard error (and `-q` drops it) so the stream stays
//! clean.

use std::io::Write;
use std::path::Path;

use serde::Serialize;

use crate::cli::args::ReplayArgs;
use crate::cli::{exit, io, load, say};
use crate::estimator::EstimatorConfig;
use crate::model::thermal::ThermalState;
use crate::model::Effect;
use crate::replay::{replay_trace, ReplayOptions, Summary};
use crate::stream::CsvStream;

/// The summary JSON: the totals under the fixed names, the run's settings, and each file.
#[derive(Debug, Serialize)]
pub struct SummaryJson<'a> {
    /// The totals over every file replayed (the fixed names).
    #[serde(flatten)]
    pub total: &'a Summary,
    /// The fueltwin version that made it.
    pub fueltwin_version: &'static str,
    /// `observer` or `simulation`.
    pub mode: String,
    /// Ambient temperature where none is measured (°C).
    pub ambient_c: f64,
    /// Start temperature where nothing is measured (°C); absent: from the vehicle file.
    pub start_c: Option<f64>,
    /// The effects switched on.
    pub effects: Vec<&'static str>,
    /// One object per file, with `file` and the same fields as the totals.
    pub files: &'a [Summary],
    /// Files that could not be replayed, with why.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub failed: Vec<FailedFile>,
}

/// A file that could not be replayed.
#[derive(Debug, Serialize)]
pub struct FailedFile {
    pub file: String,
    pub error: String,
}

/// Where the human summary goes.
struct Human {
    to_stderr: bool,
}

impl Human {
    fn print(&self, text: &str) -> anyhow::Result<()> {
        if self.to_stderr {
            if say::level() >= say::Verbosity::Normal {
                eprintln!("{text}");
            }
            return Ok(());
        }
        let mut out = std::io::stdout().lock();
        writeln!(out, "{text}")
            .and_then(|()| out.flush())
            .map_err(|e| io::write_error(Path::new("-"), e))
    }
}

/// Runs `replay`.
pub fn run(a: &ReplayArgs) -> anyhow::Result<()> {
    if !a.to_can.is_empty() {
        return crate::cli::to_can::run(a);
    }
    if a.speed != 1.0 {
        return Err(exit::usage(
            "--speed only applies with --to-can (replay runs as fast as it can)",
        ));
    }
    io::one_stdout(&[
        ("--out", a.out.as_deref()),
        ("--summary-json", a.summary_json.as_deref()),
    ])?;
    load::one_stdin(&a.files)?;
    let (mut vehicle, reader) = load::setup(a.vehicle.as_deref(), a.inputs.as_deref(), &a.can)?;
    if a.baseline {
        vehicle.effects.all_off();
    }
    let opts = ReplayOptions {
        config: EstimatorConfig {
            mode: a.mode.into(),
            default_ambient_c: a.ambient_c,
            start: a.start_c.map(ThermalState::uniform),
        },
        ..Default::default()
    };
    let human = Human {
        to_stderr: a.out.as_deref().is_some_and(io::is_stdio)
            || a.summary_json.as_deref().is_some_and(io::is_stdio),
    };
    let out_path = a.out.as_deref().unwrap_or(Path::new("-"));
    let several = a.files.len() > 1;
    let mut stream = match &a.out {
        Some(p) => {
            let w = io::create_output(p)?;
            let s = if several {
                CsvStream::with_file_column(w)
            } else {
                CsvStream::new(w)
            };
            Some(s.map_err(|e| io::write_error(p, e))?)
        }
        None => None,
    };
    let mut per_file: Vec<Summary> = Vec::new();
    let mut failed: Vec<(String, anyhow::Error)> = Vec::new();
    let mut progress = say::Progress::new("replay", a.files.len() as u64);
    for file in &a.files {
        let name = io::name(file, true);
        let trace = match load::trace(file, &reader, &vehicle) {
            Ok(t) => t,
            Err(e) if several => {
                eprintln!("error: {e:#}");
                failed.push((name.clone(), e));
                progress.advance(1, &name);
                continue;
            }
            Err(e) => return Err(e),
        };
        let mut io_err = None;
        let mut s = replay_trace(&trace, &vehicle, &opts, |r| {
            if io_err.is_some() {
                return;
            }
            if let Some(out) = stream.as_mut() {
                let w = if several {
                    out.write_in_file(r, &name)
                } else {
                    out.write(r)
                };
                if let Err(e) = w {
                    io_err = Some(e);
                }
            }
        });
        if let Some(e) = io_err {
            return Err(io::write_error(out_path, e));
        }
        s.file = name.clone();
        if s.steps == 0 {
            let e = exit::data(format!(
                "{name}: nothing usable: no estimator step (no vehicle speed over any time span)"
            ));
            if !several {
                return Err(e);
            }
            eprintln!("error: {e:#}");
            failed.push((name.clone(), e));
            progress.advance(1, &name);
            continue;
        }
        if s.measured_steps == 0 {
            say::warn(format!(
                "{name}: no measured fuel rate (column fuel_rate_gps, or a flow meter on CAN); only the prediction is summarised"
            ));
        }
        human.print(&s.human())?;
        per_file.push(s);
        progress.advance(1, &name);
    }
    drop(progress);
    let mut total = Summary::default();
    for s in &per_file {
        total.merge(s);
    }
    if per_file.is_empty() {
        total.vehicle = vehicle.name.clone();
    }
    if several {
        total.file = format!("all {} files", per_file.len());
        human.print(&total.human())?;
    }
    if let Some(out) = stream {
        out.finish().map_err(|e| io::write_error(out_path, e))?;
    }
    if let Some(p) = &a.summary_json {
        let j = SummaryJson {
            total: &total,
            fueltwin_version: env!("CARGO_PKG_VERSION"),
            mode: format!("{:?}", a.mode).to_ascii_lowercase(),
            ambient_c: a.ambient_c,
            start_c: a.start_c,
            effects: Effect::ALL
                .into_iter()
                .filter(|&e| vehicle.effects.enabled(e))
                .map(|e| e.name())
                .collect(),
            files: &per_file,
            failed: failed
                .iter()
                .map(|(f, e)| FailedFile {
                    file: f.clone(),
                    error: format!("{e:#}"),
                })
                .collect(),
        };
        io::write_text(p, &(serde_json::to_string_pretty(&j)? + "\n"))?;
    }
    if let Some((_, first)) = failed.first() {
        let kind = exit::kind_of(first);
        return Err(exit::failure(
            kind,
            format!(
                "{} of {} files could not be replayed ({}); the others are summarised above",
                failed.len(),
                a.files.len(),
                failed
                    .iter()
                    .map(|(f, _)| f.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    Ok(())
}
