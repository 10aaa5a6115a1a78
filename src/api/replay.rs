//! `replay` as a library function: each input replayed with a fresh estimator, `jobs` at a
//! time, results in the order of the inputs; its summary row, its records (when kept) and its
//! own stream file under an output folder. [`Replay::run_each`] hands each trip over as it
//! comes (the command line writes the `--out` stream so, without holding every trip);
//! [`replay`] collects them (Python). [`ReplayRun::summary_json`] is the `--summary-json`
//! document and [`write_stream`] the `--out` CSV, for both.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::api::input_args::InputFormat;
use crate::batch::trip::{RunSettings, TripRow, TripStats};
use crate::estimator::{EstimatorConfig, Mode};
use crate::exit;
use crate::model::thermal::ThermalState;
use crate::model::{Effect, Vehicle};
use crate::replay::{
    format_by_extension, incremental, replay_trace_with, FileFormat,
    ReplayOptions as EstimatorOptions, Summary, STEP_S,
};
use crate::stream::{CsvStream, StreamRecord};

use super::source::{self, Prepared};
use super::trip_file::TripFile;
use super::{Inputs, Message, Observer, OutFormat, Source};

/// The options of `replay`.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// How the inputs are read.
    pub inputs: Inputs,
    /// Observer (measurements replace the modelled state) or simulation.
    pub mode: Mode,
    /// Ambient temperature where none is measured (°C).
    pub ambient_c: f64,
    /// Start temperature of every thermal node where nothing is measured (°C); absent: from
    /// the vehicle file.
    pub start_c: Option<f64>,
    /// Every effect switched off (the paper's baseline).
    pub baseline: bool,
    /// Trips at once (absent: the cores).
    pub jobs: Option<usize>,
    /// Keep every trip's records (for the `--out` stream or a DataFrame).
    pub keep_records: bool,
    /// One stream file per trip in this folder, in this format (made if absent).
    pub out_dir: Option<(PathBuf, OutFormat)>,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            inputs: Inputs::default(),
            mode: Mode::Observer,
            ambient_c: crate::api::ranges::DEFAULT_AMBIENT_C,
            start_c: None,
            baseline: false,
            jobs: None,
            keep_records: false,
            out_dir: None,
        }
    }
}

/// A replayed trip.
#[derive(Debug, Clone)]
pub struct Trip {
    /// Its summary row (the `files` entry of the summary JSON).
    pub row: TripRow,
    /// Its records (empty unless [`ReplayOptions::keep_records`]).
    pub records: Vec<StreamRecord>,
}

/// An input that could not be replayed.
#[derive(Debug, Clone, Serialize)]
pub struct FailedFile {
    /// Its name.
    pub file: String,
    /// Why, as the command line says it.
    pub error: String,
}

/// A replay set up once for every input of a run: the vehicle, the reader and the settings.
pub struct Replay {
    prepared: Prepared,
    vehicle: Vehicle,
    opts: EstimatorOptions,
    settings: RunSettings,
    effects: Vec<&'static str>,
    jobs: usize,
    keep_records: bool,
    out_dir: Option<(PathBuf, OutFormat)>,
    ambient_c: f64,
    start_c: Option<f64>,
}

impl Replay {
    /// Resolves the vehicle, the maps and the settings; checks the options.
    pub fn new(o: &ReplayOptions) -> anyhow::Result<Replay> {
        for (flag, v) in [("ambient-c", Some(o.ambient_c)), ("start-c", o.start_c)] {
            if let (Some(r), Some(v)) = (crate::api::ranges::range_of(flag), v) {
                r.check(v).map_err(exit::usage)?;
            }
        }
        let jobs = crate::batch::jobs(o.jobs)?;
        let prepared = o.inputs.prepare()?;
        let mut vehicle = prepared.vehicle.clone();
        if o.baseline {
            vehicle.effects.all_off();
        }
        let effects: Vec<&'static str> = Effect::ALL
            .into_iter()
            .filter(|&e| vehicle.effects.enabled(e))
            .map(|e| e.name())
            .collect();
        let settings = RunSettings {
            mode: mode_name(o.mode).to_string(),
            default_ambient_c: o.ambient_c,
            start_c: o.start_c,
            effects_on: effects.join(","),
            baseline: o.baseline,
            fueltwin_version: env!("CARGO_PKG_VERSION").to_string(),
        };
        let opts = EstimatorOptions {
            config: EstimatorConfig {
                mode: o.mode,
                default_ambient_c: o.ambient_c,
                start: o.start_c.map(ThermalState::uniform),
            },
            ..Default::default()
        };
        Ok(Replay {
            prepared,
            vehicle,
            opts,
            settings,
            effects,
            jobs,
            keep_records: o.keep_records,
            out_dir: o.out_dir.clone(),
            ambient_c: o.ambient_c,
            start_c: o.start_c,
        })
    }

    /// The vehicle replayed (effects as the options set them).
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// Replays every source, `jobs` at a time, and hands each result to `emit` in the order of
    /// the sources with its messages (said first) going to `obs`; a source's failure is the
    /// `Err` of its result. An error from `emit` stops the run.
    pub fn run_each(
        &self,
        sources: &[Source],
        obs: &mut dyn Observer,
        mut emit: impl FnMut(usize, anyhow::Result<Trip>) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let out_paths = match &self.out_dir {
            Some((d, f)) => {
                std::fs::create_dir_all(d).map_err(|e| {
                    exit::io(format!("--out-dir: cannot create {}: {e}", d.display()))
                })?;
                Some(out_paths(sources, d, *f)?)
            }
            None => None,
        };
        let names: Vec<String> = sources.iter().map(Source::name).collect();
        // One trip with a core to spare reads its file on a thread of its own; several share
        // the cores a trip each.
        let two_threads = self.jobs > 1 && sources.len() == 1;
        obs.begin("replay", sources.len() as u64);
        let obs = std::cell::RefCell::new(obs);
        let run = crate::batch::run_ordered(
            self.jobs,
            sources.len(),
            |i| {
                let out = out_paths.as_ref().map(|p| p[i].as_path());
                self.one(&sources[i], &names[i], out, two_threads)
            },
            |i| obs.borrow_mut().advance(1, &names[i]),
            |i, (said, result)| {
                let mut o = obs.borrow_mut();
                said.iter().for_each(|m| o.message(m));
                if let (Err(e), true) = (&result, sources.len() > 1) {
                    o.input_failed(e);
                }
                drop(o);
                emit(i, result)
            },
        );
        obs.into_inner().end();
        run
    }

    /// One trip: read, replay, its row and records, its stream file at `out`; a file replayed
    /// as it is read is read on a thread of its own with `two_threads`.
    fn one(
        &self,
        src: &Source,
        name: &str,
        out: Option<&Path>,
        two_threads: bool,
    ) -> (Vec<Message>, anyhow::Result<Trip>) {
        if let Some(path) = self.incremental(src) {
            return self.one_as_read(path, name, out, two_threads);
        }
        let (trace, mut said) = match source::read(src, &self.prepared, &self.vehicle) {
            Ok(t) => t,
            Err(e) => return (Vec::new(), Err(e)),
        };
        let result = self.replay_trace(&trace, name, out, &mut said);
        (said, result)
    }

    /// The file of `src` where it is replayed as it is read ([`crate::replay::incremental`]):
    /// a file (not `-`) that is CSV by its extension, the format left to it.
    fn incremental<'s>(&self, src: &'s Source) -> Option<&'s Path> {
        match src {
            Source::Path(p)
                if !super::io::is_stdio(p)
                    && self.prepared.reader.format == InputFormat::Auto
                    && format_by_extension(p) == Some(FileFormat::Csv) =>
            {
                Some(p)
            }
            _ => None,
        }
    }

    /// [`Replay::one`] for a CSV file replayed as it is read (a long-format export is read
    /// whole, as before): the same row, records, stream file and messages.
    fn one_as_read(
        &self,
        path: &Path,
        name: &str,
        out: Option<&Path>,
        two_threads: bool,
    ) -> (Vec<Message>, anyhow::Result<Trip>) {
        let opened = match incremental::open(path, &self.prepared.reader.columns, &self.vehicle) {
            Ok(o) => o,
            Err(e) => return (Vec::new(), Err(e)),
        };
        let csv = match opened {
            incremental::Opened::Whole(trace) => {
                super::load::log_read(&trace, trace.span());
                let mut said = source::messages(&trace);
                let result = self.replay_trace(&trace, name, out, &mut said);
                return (said, result);
            }
            incremental::Opened::Stream(csv) => csv,
        };
        let mut said = Vec::new();
        let result = self.replay_with(name, out, &mut said, |stream_fields, sink| {
            let done = csv.run(&self.vehicle, &self.opts, stream_fields, two_threads, |r| {
                sink.take(r)
            })?;
            super::load::log_read(&done.trace, done.span);
            Ok((done.summary, source::messages(&done.trace)))
        });
        (said, result)
    }

    /// Replays one read trace with a fresh estimator (see [`Replay::replay_with`]).
    fn replay_trace(
        &self,
        trace: &crate::signals::Trace,
        name: &str,
        out: Option<&Path>,
        said: &mut Vec<Message>,
    ) -> anyhow::Result<Trip> {
        self.replay_with(name, out, said, |stream_fields, sink| {
            let s = replay_trace_with(trace, &self.vehicle, &self.opts, stream_fields, |r| {
                sink.take(r)
            });
            Ok((s, Vec::new()))
        })
    }

    /// One trip replayed by `run` (given whether the stream's fields are wanted, and the sink
    /// of its records; it gives the summary and the input's messages): its row, its records
    /// when kept, its stream file; a trip without any step is nothing usable (exit 3), and a
    /// failed run leaves no stream file.
    fn replay_with(
        &self,
        name: &str,
        out: Option<&Path>,
        said: &mut Vec<Message>,
        run: impl FnOnce(bool, &mut RecordSink) -> anyhow::Result<(Summary, Vec<Message>)>,
    ) -> anyhow::Result<Trip> {
        let file = match (out, &self.out_dir) {
            (Some(p), Some((_, f))) => Some((TripFile::create(p, *f)?, p)),
            _ => None,
        };
        // The wind band, the running mpg and the load are in the records and the stream, not
        // in the trip's row (`TripStats` and the summary read none of them).
        let stream_fields = self.keep_records || file.is_some();
        let mut sink = RecordSink {
            stats: TripStats::default(),
            records: Vec::new(),
            keep_records: self.keep_records,
            file,
            err: None,
        };
        let (mut s, read_said) = match run(stream_fields, &mut sink) {
            Ok(r) => r,
            Err(e) => {
                if let Some((f, p)) = sink.file.take() {
                    drop(f);
                    let _ = std::fs::remove_file(p);
                }
                return Err(e);
            }
        };
        said.extend(read_said);
        let RecordSink {
            stats,
            records,
            file,
            err,
            ..
        } = sink;
        if let Some(e) = err {
            return Err(e);
        }
        s.file = name.to_string();
        if s.steps == 0 {
            if let Some((f, p)) = file {
                drop(f);
                let _ = std::fs::remove_file(p);
            }
            return Err(exit::data(format!(
                "{name}: nothing usable: no estimator step (no vehicle speed over any time span)"
            )));
        }
        if let Some((f, p)) = file {
            f.finish().map_err(|e| crate::api::io::write_error(p, e))?;
        }
        if s.measured_steps == 0 {
            said.push(Message::Warning(format!(
                "{name}: no measured fuel rate (column fuel_rate_gps, or a flow meter on CAN); only the prediction is summarised"
            )));
        }
        Ok(Trip {
            row: stats.row(s, &self.settings),
            records,
        })
    }

    /// The run's result from the trips replayed and the inputs that failed (name, error), of
    /// `inputs` inputs.
    pub fn finish(
        &self,
        trips: Vec<Trip>,
        failed: Vec<(String, anyhow::Error)>,
        inputs: usize,
    ) -> ReplayRun {
        let mut total = Summary::default();
        for t in &trips {
            total.merge(&t.row.summary);
        }
        if trips.is_empty() {
            total.vehicle = self.vehicle.name.clone();
        }
        if inputs > 1 {
            total.file = format!("all {} files", trips.len());
        }
        ReplayRun {
            total,
            trips,
            first_kind: failed.first().map(|(_, e)| exit::kind_of(e)),
            failed: failed
                .iter()
                .map(|(f, e)| FailedFile {
                    file: f.clone(),
                    error: format!("{e:#}"),
                })
                .collect(),
            inputs,
            mode: self.settings.mode.clone(),
            ambient_c: self.ambient_c,
            start_c: self.start_c,
            effects: self.effects.clone(),
        }
    }
}

/// The name of a mode as the summaries write it.
fn mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Observer => "observer",
        Mode::Simulation => "simulation",
    }
}

/// The stream file of each input under `dir`: `STEM.EXT` (`standard-input.EXT` for `-`). Two
/// inputs with the same stem would overwrite each other: a usage error naming both.
pub fn out_paths(sources: &[Source], dir: &Path, f: OutFormat) -> anyhow::Result<Vec<PathBuf>> {
    let mut seen: std::collections::HashMap<PathBuf, String> = Default::default();
    let mut out = Vec::with_capacity(sources.len());
    for s in sources {
        let stem = match s {
            Source::Path(p) if crate::api::io::is_stdio(p) => "standard-input".to_string(),
            Source::Path(p) => stem_of(p),
            Source::Bytes { name, .. } => stem_of(Path::new(name)),
        };
        let p = dir.join(format!("{stem}.{}", f.ext()));
        let shown = match s {
            Source::Path(p) => p.display().to_string(),
            Source::Bytes { name, .. } => name.clone(),
        };
        if let Some(other) = seen.insert(p.clone(), shown.clone()) {
            return Err(exit::usage(format!(
                "--out-dir: {other} and {shown} would both be written to {}; replay them into separate folders",
                p.display()
            )));
        }
        out.push(p);
    }
    Ok(out)
}

/// The file name without its extension (`trip` for a name without one).
fn stem_of(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "trip".into())
}

/// The result of a replay run.
#[derive(Debug, Clone)]
pub struct ReplayRun {
    /// The totals over every trip replayed (`file` is `all N files` for several inputs).
    pub total: Summary,
    /// The trips replayed, in the order of the inputs.
    pub trips: Vec<Trip>,
    /// The inputs that could not be replayed, in order.
    pub failed: Vec<FailedFile>,
    /// How many inputs there were.
    pub inputs: usize,
    /// The run's settings, as the summary JSON writes them.
    mode: String,
    ambient_c: f64,
    start_c: Option<f64>,
    effects: Vec<&'static str>,
    /// The exit status of the first input that failed, for [`ReplayRun::failure`].
    first_kind: Option<exit::ExitKind>,
}

/// The summary JSON (`--summary-json`): the totals under the fixed names, the run's settings,
/// and each file.
#[derive(Debug, Serialize)]
pub struct SummaryJson<'a> {
    /// The totals over every file replayed (the fixed names).
    #[serde(flatten)]
    pub total: &'a Summary,
    /// The fueltwin version that made it.
    pub fueltwin_version: &'static str,
    /// `observer` or `simulation`.
    pub mode: &'a str,
    /// Ambient temperature where none is measured (°C).
    pub ambient_c: f64,
    /// Start temperature where nothing is measured (°C); absent: from the vehicle file.
    pub start_c: Option<f64>,
    /// The effects switched on.
    pub effects: &'a [&'static str],
    /// One object per file, with `file` and the same fields as the totals, the fuel of each
    /// effect, the trip's conditions and the run's settings (the rows of the summary tables).
    pub files: Vec<&'a TripRow>,
    /// Files that could not be replayed, with why.
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    pub failed: &'a [FailedFile],
}

impl ReplayRun {
    /// The `--summary-json` document.
    pub fn summary_json(&self) -> SummaryJson<'_> {
        SummaryJson {
            total: &self.total,
            fueltwin_version: env!("CARGO_PKG_VERSION"),
            mode: &self.mode,
            ambient_c: self.ambient_c,
            start_c: self.start_c,
            effects: &self.effects,
            files: self.trips.iter().map(|t| &t.row).collect(),
            failed: &self.failed,
        }
    }

    /// The `--summary-json` document as text, as the command line writes it.
    pub fn summary_json_text(&self) -> anyhow::Result<String> {
        Ok(serde_json::to_string_pretty(&self.summary_json())? + "\n")
    }

    /// The per-trip rows.
    pub fn rows(&self) -> Vec<TripRow> {
        self.trips.iter().map(|t| t.row.clone()).collect()
    }

    /// The failure the command line exits with when some inputs could not be replayed: the
    /// first one's status, naming every one.
    pub fn failure(&self) -> Option<anyhow::Error> {
        let kind = self.first_kind?;
        Some(exit::failure(
            kind,
            format!(
                "{} of {} files could not be replayed ({}); the others are summarised above",
                self.failed.len(),
                self.inputs,
                self.failed
                    .iter()
                    .map(|f| f.file.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ))
    }
}

/// Writes the `--out` stream of `trips` (with a last column `file` when `with_file`).
pub fn write_stream<W: std::io::Write>(
    trips: &[Trip],
    with_file: bool,
    out: W,
) -> std::io::Result<W> {
    let mut s = if with_file {
        CsvStream::with_file_column(out)?
    } else {
        CsvStream::new(out)?
    };
    for t in trips {
        for r in &t.records {
            if with_file {
                s.write_in_file(r, &t.row.summary.file)?;
            } else {
                s.write(r)?;
            }
        }
    }
    s.finish()
}

/// Replays every source and collects the result (records kept as the options say). A single
/// input that fails is the error; of several, the failures are in [`ReplayRun::failed`] (and
/// [`ReplayRun::failure`] is the command line's error for them).
pub fn replay(
    sources: &[Source],
    o: &ReplayOptions,
    obs: &mut dyn Observer,
) -> anyhow::Result<ReplayRun> {
    let r = Replay::new(o)?;
    let sources = source::expand(sources)?;
    let several = sources.len() > 1;
    let mut trips = Vec::new();
    let mut failed = Vec::new();
    r.run_each(&sources, obs, |i, result| {
        match result {
            Ok(t) => trips.push(t),
            Err(e) if several => failed.push((sources[i].name(), e)),
            Err(e) => return Err(e),
        }
        Ok(())
    })?;
    Ok(r.finish(trips, failed, sources.len()))
}
/// Where a trip's records go: its statistics, its records when kept, its stream file (the
/// first write error kept, the rest of the records then not written).
struct RecordSink<'a> {
    stats: TripStats,
    records: Vec<StreamRecord>,
    keep_records: bool,
    file: Option<(TripFile, &'a Path)>,
    err: Option<anyhow::Error>,
}

impl RecordSink<'_> {
    /// Takes one record. Always inlined into the replay loop, as the trip statistics were
    /// before the sink had a type (out of line: a call a step, 1.8 M instructions of a 10 Hz
    /// UDDS×10 replay).
    #[inline(always)]
    fn take(&mut self, r: &StreamRecord) {
        self.stats.record(r, STEP_S);
        if self.err.is_some() {
            return;
        }
        if self.keep_records {
            self.records.push(*r);
        }
        if let Some((f, p)) = self.file.as_mut() {
            if let Err(e) = f.write(r) {
                self.err = Some(crate::api::io::write_error(p, e));
            }
        }
    }
}
