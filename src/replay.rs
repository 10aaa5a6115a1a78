//! Offline replay: the estimator over recorded files, as fast as it can, on the file's own
//! clock. Diagnose and calibrate drive the same functions.

use std::path::Path;

use serde::Serialize;

use crate::cli::exit;
use crate::estimator::{Estimator, EstimatorConfig, LITRES_PER_GALLON, METRES_PER_MILE};
use crate::model::Vehicle;
use crate::signals::plausible::Plausible;
use crate::signals::{default_stale_after_s, read_csv, ColumnMap, Trace, CHANNEL_COUNT};
use crate::stream::StreamRecord;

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

/// What a replay of one trip (or several) amounts to. The first nine fields are fixed names.
#[derive(Debug, Clone, Serialize, PartialEq, Default)]
pub struct Summary {
    pub distance_km: f64,
    pub duration_s: f64,
    pub steps: u64,
    pub fuel_measured_g: f64,
    pub fuel_predicted_g: f64,
    /// (predicted − measured)/measured over the steps with a measurement (%).
    pub fuel_error_pct: Option<f64>,
    /// RMS of the measured − predicted fuel rate over the steps with a measurement (g/s).
    pub rate_rmse_gps: Option<f64>,
    pub mpg_measured: Option<f64>,
    pub mpg_predicted: Option<f64>,
    /// Source file(s).
    pub file: String,
    /// Vehicle name.
    pub vehicle: String,
    /// Steps that had a measured fuel rate.
    pub measured_steps: u64,
    /// Predicted fuel over the steps with a measurement (g).
    pub fuel_predicted_matched_g: f64,
    /// Number of input problems reported while reading.
    pub input_warnings: usize,
    #[serde(skip)]
    sum_sq_gps2: f64,
    #[serde(skip)]
    distance_matched_m: f64,
    #[serde(skip)]
    density_kg_per_l: f64,
    #[serde(skip)]
    first_s: Option<f64>,
    #[serde(skip)]
    last_s: Option<f64>,
    #[serde(skip)]
    last_dt_s: f64,
}

impl Summary {
    fn finish(&mut self) {
        let n = self.measured_steps as f64;
        self.rate_rmse_gps = (n > 0.0).then(|| (self.sum_sq_gps2 / n).sqrt());
        self.fuel_error_pct = (self.fuel_measured_g > 0.0).then(|| {
            100.0 * (self.fuel_predicted_matched_g - self.fuel_measured_g) / self.fuel_measured_g
        });
        let g_per_gal = self.density_kg_per_l * 1000.0 * LITRES_PER_GALLON;
        let mpg =
            |m: f64, g: f64| (g > 0.0 && m > 0.0).then(|| m / METRES_PER_MILE / (g / g_per_gal));
        self.mpg_predicted = mpg(self.distance_km * 1000.0, self.fuel_predicted_g);
        self.mpg_measured = mpg(self.distance_matched_m, self.fuel_measured_g);
    }

    /// Adds another trip's totals (several files replayed as one campaign).
    pub fn merge(&mut self, o: &Summary) {
        if self.file.is_empty() {
            self.file = o.file.clone();
        } else {
            self.file = format!("{}, {}", self.file, o.file);
        }
        self.vehicle = o.vehicle.clone();
        self.distance_km += o.distance_km;
        self.duration_s += o.duration_s;
        self.steps += o.steps;
        self.fuel_measured_g += o.fuel_measured_g;
        self.fuel_predicted_g += o.fuel_predicted_g;
        self.measured_steps += o.measured_steps;
        self.fuel_predicted_matched_g += o.fuel_predicted_matched_g;
        self.input_warnings += o.input_warnings;
        self.sum_sq_gps2 += o.sum_sq_gps2;
        self.distance_matched_m += o.distance_matched_m;
        self.density_kg_per_l = o.density_kg_per_l;
        self.finish();
    }

    /// The short human summary printed on the terminal.
    pub fn human(&self) -> String {
        let f = |x: Option<f64>, p: usize| x.map_or("n/a".to_string(), |v| format!("{v:.p$}"));
        format!(
            "{}\n  vehicle     {}\n  distance    {:.2} km in {:.0} s ({} steps)\n  fuel        measured {}, predicted {:.1} g, error {} %\n  economy     measured {} mpg, predicted {} mpg\n  rate RMSE   {} g/s{}",
            self.file,
            self.vehicle,
            self.distance_km,
            self.duration_s,
            self.steps,
            if self.measured_steps > 0 {
                format!("{:.1} g", self.fuel_measured_g)
            } else {
                "n/a (no measured fuel rate)".to_string()
            },
            self.fuel_predicted_g,
            f(self.fuel_error_pct, 2),
            f(self.mpg_measured, 2),
            f(self.mpg_predicted, 2),
            f(self.rate_rmse_gps, 4),
            if self.input_warnings > 0 { format!("\n  input       {} problems reported (see above)", self.input_warnings) } else { String::new() }
        )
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
    can: Option<&std::sync::Arc<crate::signals::can_map::CanMap>>,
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
        FileFormat::Csv => {
            let mut t = read_csv(path, map, vehicle.fuel.density_kg_per_l).map_err(csv_failure)?;
            Plausible::for_vehicle(vehicle).retain(&mut t);
            t
        }
    };
    check_span(&trace)?;
    Ok(trace)
}

/// Reads a recorded file from any reader (standard input, say) in `format`; `origin` names
/// it in messages. Errors carry their exit status as [`load_trace_with`]'s do.
pub fn load_trace_from<R: std::io::BufRead>(
    reader: R,
    origin: &str,
    format: FileFormat,
    map: &ColumnMap,
    vehicle: &Vehicle,
    can: Option<&std::sync::Arc<crate::signals::can_map::CanMap>>,
) -> anyhow::Result<Trace> {
    let trace = match format {
        FileFormat::Candump => load_log_trace(reader, origin, vehicle, can)?,
        FileFormat::Csv => {
            let mut t = crate::signals::csv_input::read_csv_from(
                reader,
                origin,
                map,
                vehicle.fuel.density_kg_per_l,
            )
            .map_err(csv_failure)?;
            // The CAN decoder applies the same bounds to candump logs as it reads them.
            Plausible::for_vehicle(vehicle).retain(&mut t);
            t
        }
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
fn csv_failure(e: crate::signals::csv_input::CsvError) -> anyhow::Error {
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
    mut sink: impl FnMut(&StreamRecord),
) -> Summary {
    let mut est = Estimator::new(vehicle, opts.config);
    let mut s = Summary::start(&trace.origin, vehicle, trace.warning_count);
    for tick in trace.ticks(STEP_S, opts.stale_after_s) {
        let e = est.step(&tick.inputs, STEP_S);
        s.record(tick.time_s, &e, STEP_S);
        sink(&StreamRecord {
            time_s: tick.time_s,
            unix_time_s: trace.start_unix_s.map(|u| u + tick.time_s),
            estimate: e,
            ages_s: tick.ages_s,
        });
    }
    s.close();
    s
}

impl Summary {
    /// An empty summary of a trip from `file` with `vehicle`; `input_warnings` problems were
    /// reported while reading it.
    pub fn start(file: &str, vehicle: &Vehicle, input_warnings: usize) -> Summary {
        Summary {
            file: file.to_string(),
            vehicle: vehicle.name.clone(),
            input_warnings,
            density_kg_per_l: vehicle.fuel.density_kg_per_l,
            ..Default::default()
        }
    }

    /// Adds one step of `dt_s` at `time_s`: the one accumulation offline replay and the
    /// daemon (`run --from-log`) share, so their summaries mean the same.
    pub fn record(&mut self, time_s: f64, e: &crate::estimator::Estimate, dt_s: f64) {
        self.first_s.get_or_insert(time_s);
        self.last_s = Some(time_s);
        self.last_dt_s = dt_s;
        self.steps += 1;
        if let Some(r) = e.residual_gps {
            self.measured_steps += 1;
            self.sum_sq_gps2 += r * r;
            self.distance_matched_m += e.power.road.mean_speed_mps * dt_s;
        }
        self.fuel_predicted_g = e.fuel_predicted_g;
        self.fuel_measured_g = e.fuel_measured_g;
        self.fuel_predicted_matched_g = e.fuel_predicted_matched_g;
        self.distance_km = e.distance_m / 1000.0;
    }

    /// Closes the summary after the last [`Summary::record`]: duration, error, RMSE, economy.
    pub fn close(&mut self) {
        self.duration_s = match (self.first_s, self.last_s) {
            (Some(a), Some(b)) => b - a + self.last_dt_s,
            _ => 0.0,
        };
        self.finish();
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
    map: Option<&std::sync::Arc<crate::signals::can_map::CanMap>>,
) -> anyhow::Result<Trace> {
    let map = match map {
        Some(m) if m.fuel == vehicle.fuel && m.plausible == Plausible::for_vehicle(vehicle) => {
            std::sync::Arc::clone(m)
        }
        Some(m) => {
            let mut m = (**m).clone();
            m.set_vehicle(vehicle);
            std::sync::Arc::new(m)
        }
        None => {
            crate::daemon::config::Config::builtin(Some(vehicle))
                .map_err(|e| exit::usage(e.to_string()))?
                .map
        }
    };
    let (mut trace, stats) = crate::signals::can_map::read_candump(reader, origin, &map);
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
