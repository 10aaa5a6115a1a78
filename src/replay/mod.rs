//! Offline replay: the estimator over recorded files, as fast as it can, on the file's own
//! clock. Diagnose and calibrate drive the same functions; [`incremental`] replays a CSV file as it
//! is read.

mod halves;
mod handoff;
pub mod incremental;
mod pipeline;

use std::path::Path;

use crate::estimator::{Estimator, EstimatorConfig};
use crate::exit;
use crate::model::Vehicle;
use crate::signals::plausible::Plausible;
use crate::signals::{default_stale_after_s, read_csv, ColumnMap, Trace, CHANNEL_COUNT};
use crate::stream::StreamRecord;
pub use crate::summary::Summary;

/// The estimator's step (s).
pub const STEP_S: f64 = 0.1;

/// How to replay.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    pub config: EstimatorConfig,
    /// Staleness limit per input (s).
    pub stale_after_s: [f64; CHANNEL_COUNT],
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            config: EstimatorConfig::default(),
            stale_after_s: default_stale_after_s(),
        }
    }
}

/// The format of a recorded file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileFormat {
    /// Canonical CSV, or any layout through a column map.
    Csv,
    /// A candump log (`candump -L`).
    Candump,
}

/// The format of `path` by its extension (`.log` candump; `.csv`, `.txt` or none CSV); `None`
/// for another extension.
pub fn format_by_extension(path: &Path) -> Option<FileFormat> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "log" => Some(FileFormat::Candump),
        "csv" | "txt" | "" => Some(FileFormat::Csv),
        _ => None,
    }
}

/// The format of text by its first non-blank line: a candump line starts with `(` and a time
/// stamp, a CSV file with its header.
pub fn format_by_content(head: &[u8]) -> FileFormat {
    let first = head
        .split(|&b| b == b'\n')
        .map(|l| l.trim_ascii())
        .find(|l| !l.is_empty());
    match first {
        Some(l) if l.starts_with(b"(") && l.get(1).is_some_and(u8::is_ascii_digit) => {
            FileFormat::Candump
        }
        _ => FileFormat::Csv,
    }
}

/// Reads a recorded file into a trace: CSV through a column map, candump logs (`.log`) through
/// the built-in signal map (`config/fueltwin.toml`).
pub fn load_trace(path: &Path, map: &ColumnMap, vehicle: &Vehicle) -> anyhow::Result<Trace> {
    load_trace_with(path, map, vehicle, None)
}

/// As [`load_trace`], with the signal map for candump logs given (`None`: the built-in one).
pub fn load_trace_with(
    path: &Path,
    map: &ColumnMap,
    vehicle: &Vehicle,
    can: Option<&SignalMap>,
) -> anyhow::Result<Trace> {
    let format = format_by_extension(path).ok_or_else(|| {
        exit::usage(format!(
            "{}: unknown file type `.{}`; replay reads CSV files (.csv) and candump logs (.log); say which with --format csv|candump",
            path.display(),
            path.extension().map(|e| e.to_string_lossy()).unwrap_or_default()
        ))
    })?;
    let name = path.display().to_string();
    let trace = match format {
        FileFormat::Candump => {
            let f = std::fs::File::open(path)
                .map_err(|e| exit::io(format!("cannot open {name}: {e}")))?;
            let r = std::io::BufReader::with_capacity(1 << 16, f);
            load_log_trace(r, &name, vehicle, can)?
        }
        FileFormat::Csv => filter_csv(
            read_csv(path, map, vehicle.fuel.density_kg_per_l).map_err(csv_failure)?,
            vehicle,
        ),
    };
    check_span(&trace)?;
    Ok(trace)
}

/// What a CSV file's trace meets once read: the lean-burn rule for a fuel rate derived from
/// the MAF, then the plausibility bounds (the CAN decoder applies the same bounds to candump
/// logs as it reads them).
fn filter_csv(mut t: Trace, vehicle: &Vehicle) -> Trace {
    crate::signals::long_format::drop_maf_fuel_for_lean_burn(&mut t, vehicle);
    Plausible::for_vehicle(vehicle).retain(&mut t);
    t
}

/// [`filter_csv`] and the span check: a CSV trace as [`load_trace_with`] gives it.
pub(crate) fn settle_csv(t: Trace, vehicle: &Vehicle) -> anyhow::Result<Trace> {
    let t = filter_csv(t, vehicle);
    check_span(&t)?;
    Ok(t)
}

/// Reads a recorded file from any reader (standard input, say) in `format`; `origin` names
/// it in messages. Errors carry their exit status as [`load_trace_with`]'s do.
pub fn load_trace_from<R: std::io::BufRead>(
    reader: R,
    origin: &str,
    format: FileFormat,
    map: &ColumnMap,
    vehicle: &Vehicle,
    can: Option<&SignalMap>,
) -> anyhow::Result<Trace> {
    let trace = match format {
        FileFormat::Candump => load_log_trace(reader, origin, vehicle, can)?,
        FileFormat::Csv => filter_csv(
            crate::signals::csv_input::read_csv_from(
                reader,
                origin,
                map,
                vehicle.fuel.density_kg_per_l,
            )
            .map_err(csv_failure)?,
            vehicle,
        ),
    };
    check_span(&trace)?;
    Ok(trace)
}

fn check_span(trace: &Trace) -> anyhow::Result<()> {
    if let Some((a, b)) = trace.span() {
        crate::limits::check_span(&trace.origin, a, b).map_err(exit::data)?;
    }
    Ok(())
}

/// A CSV reader's error with its exit status: unreadable 4, nothing usable 3.
pub(crate) fn csv_failure(e: crate::signals::csv_input::CsvError) -> anyhow::Error {
    use crate::signals::csv_input::CsvError;
    match e {
        CsvError::Io { .. } => exit::io(e.to_string()),
        CsvError::Format { .. } => exit::data(e.to_string()),
    }
}

/// Replays one trace with a fresh estimator; `sink` sees every record.
pub fn replay_trace(
    trace: &Trace,
    vehicle: &Vehicle,
    opts: &ReplayOptions,
    sink: impl FnMut(&StreamRecord),
) -> Summary {
    replay_trace_with(trace, vehicle, opts, true, sink)
}

/// As [`replay_trace`], with the fields only a stream reads worked out or not
/// (`stream_fields`; see [`Estimator::set_stream_fields`]): a caller whose sink reads only the
/// summary's fields leaves them out, and its records carry NaN or `None` there.
pub fn replay_trace_with(
    trace: &Trace,
    vehicle: &Vehicle,
    opts: &ReplayOptions,
    stream_fields: bool,
    mut sink: impl FnMut(&StreamRecord),
) -> Summary {
    let mut est = Estimator::new(vehicle, opts.config);
    est.set_stream_fields(stream_fields);
    let mut s = Summary::start(&trace.origin, vehicle, trace.warning_count);
    let mut ticks = trace.ticks(STEP_S, opts.stale_after_s);
    // One record for the whole trip, its parts written in place every step: the tick's ages
    // by the resampler, the estimate by the step (each about 250 and 500 bytes; a tick and an
    // estimate built apart and moved into a new record were copied twice a step).
    let mut ages_s = [None; CHANNEL_COUNT];
    let Some((time_s, inputs)) = ticks.next_into(&mut ages_s) else {
        s.close();
        return s;
    };
    let mut rec = StreamRecord {
        time_s,
        unix_time_s: trace.start_unix_s.map(|u| u + time_s),
        estimate: est.step(&inputs, STEP_S),
        ages_s,
    };
    loop {
        s.record(rec.time_s, &rec.estimate, STEP_S);
        sink(&rec);
        // The tick's inputs are read where the resampler keeps them (a copy of their ~240
        // bytes every step was about 1 % of a whole replay).
        let Some(time_s) = ticks.advance(&mut rec.ages_s) else {
            break;
        };
        rec.time_s = time_s;
        rec.unix_time_s = trace.start_unix_s.map(|u| u + time_s);
        est.step_into(ticks.inputs(), STEP_S, &mut rec.estimate);
    }
    s.close();
    s
}

/// The signal map candump logs are read with: one given (a `--config`'s, or one with `--bus`
/// applied), or the built-in one for a vehicle, made when the first candump log is read and then
/// shared by every log and thread. Lazy because the built-in map parses its DBC files, 7.5 M
/// instructions that a replay of CSV files (1.7 % of a 10 Hz hour's replay) never needed.
#[derive(Debug)]
pub enum SignalMap {
    /// A map made already.
    Given(std::sync::Arc<crate::decoder::CanMap>),
    /// The built-in map for the vehicle, made on first use.
    Builtin {
        vehicle: Box<Vehicle>,
        map: std::sync::OnceLock<std::sync::Arc<crate::decoder::CanMap>>,
    },
}

impl SignalMap {
    /// A map made already.
    pub fn given(map: crate::decoder::CanMap) -> Self {
        SignalMap::Given(std::sync::Arc::new(map))
    }

    /// The built-in map for `vehicle`, made on first use.
    pub fn builtin(vehicle: &Vehicle) -> Self {
        SignalMap::Builtin {
            vehicle: Box::new(vehicle.clone()),
            map: std::sync::OnceLock::new(),
        }
    }

    /// The map, made now if it is the built-in one and not made yet (two threads asking at once
    /// may both make it; one is kept: the same map).
    pub fn get(&self) -> anyhow::Result<&std::sync::Arc<crate::decoder::CanMap>> {
        match self {
            SignalMap::Given(m) => Ok(m),
            SignalMap::Builtin { vehicle, map } => {
                if let Some(m) = map.get() {
                    return Ok(m);
                }
                let mut made = crate::config::daemon::builtin_map(vehicle)?;
                made.set_vehicle(vehicle);
                Ok(map.get_or_init(|| std::sync::Arc::new(made)))
            }
        }
    }
}

/// A candump log as a trace for replay, diagnose and calibrate: through `map`, or the
/// built-in `config/fueltwin.toml` when `None`; volumes become mass with `vehicle`'s fuel. A
/// log with no vehicle speed in it is a [`exit::data`] failure that says why (nothing parsed,
/// every frame on an interface the map does not read, no speed signal).
fn load_log_trace<R: std::io::BufRead>(
    reader: R,
    origin: &str,
    vehicle: &crate::model::Vehicle,
    map: Option<&SignalMap>,
) -> anyhow::Result<Trace> {
    let map = match map {
        Some(m) => Some(m.get()?),
        None => None,
    };
    let map = match map {
        Some(m) if m.fuel == vehicle.fuel && m.plausible == Plausible::for_vehicle(vehicle) => {
            std::sync::Arc::clone(m)
        }
        Some(m) => {
            let mut m = (**m).clone();
            m.set_vehicle(vehicle);
            std::sync::Arc::new(m)
        }
        None => std::sync::Arc::new(crate::config::daemon::builtin_map(vehicle)?),
    };
    let (mut trace, stats) = crate::decoder::read_candump(reader, origin, &map);
    trace.start_unix_s = stats.start_us.map(|us| us as f64 / 1e6);
    if trace.span().is_some() {
        return Ok(trace);
    }
    let reads = map
        .buses
        .iter()
        .map(|b| format!("{} = {}", b.interface, b.name))
        .collect::<Vec<_>>()
        .join(", ");
    let first = |n: usize| {
        trace
            .warnings
            .iter()
            .take(n)
            .map(|w| w.strip_prefix(&format!("{origin}: ")).unwrap_or(w))
            .collect::<Vec<_>>()
            .join("; ")
    };
    let why = if stats.frames == 0 && stats.bad_lines == 0 {
        "empty: no candump line in it".to_string()
    } else if stats.frames == 0 {
        format!(
            "no line parsed as a candump frame ({} bad lines); first problems: {}. Is it a `candump -L` log?",
            stats.bad_lines,
            first(3)
        )
    } else if stats.other_interface == stats.frames {
        let suggest = map
            .buses
            .iter()
            .zip(&stats.other_interfaces)
            .map(|(b, i)| format!("--bus {}={i}", b.name))
            .collect::<Vec<_>>()
            .join(" ");
        format!(
            "every frame was on interfaces {}, which the map does not read (it reads {reads}); pass {suggest} (or the pairs that match your logger)",
            stats.other_interfaces.join(", ")
        )
    } else {
        format!(
            "no vehicle speed in {} frames (sources: {}; {} frames on other interfaces, {} unknown ids); first problems: {}",
            stats.frames,
            map.sources[crate::signals::Channel::Speed.index()].join(", "),
            stats.other_interface,
            stats.unknown_ids,
            first(3)
        )
    };
    Err(exit::data(format!("{origin}: nothing usable: {why}")))
}
