//! Reading the recorded inputs of `replay`, `diagnose`, `calibrate` and `watch`: the column map
//! for CSV, the signal map for candump logs with `--bus NAME=IFACE` applied, the format
//! (`--format`, or the extension, or for `-` the first line), and the warnings of each file
//! through [`say`]. Reading every input of diagnose and calibrate is `crate::api::source::every`.

use std::path::Path;

use crate::api::input_args::{CanInputArgs, InputFormat};
use crate::api::{io, resolve, say};
use crate::exit;
use crate::model::Vehicle;
use crate::replay::{format_by_content, load_trace_from, load_trace_with, FileFormat, SignalMap};
use crate::signals::{ColumnMap, Trace};

/// Longest input read from standard input (bytes), as for a CSV file.
const MAX_STDIN_BYTES: u64 = 2 << 30;

/// How to read the inputs of one command.
pub struct Reader {
    /// The column map for CSV.
    pub columns: ColumnMap,
    /// The signal map for candump logs (interfaces renamed by `--bus`), the built-in one made
    /// when the first candump log is read.
    pub can: SignalMap,
    /// `--format`.
    pub format: InputFormat,
}

/// Parses `--bus NAME=IFACE` arguments.
pub fn parse_bus(specs: &[String]) -> anyhow::Result<Vec<(String, String)>> {
    specs
        .iter()
        .map(|s| match s.split_once('=') {
            Some((n, i)) if !n.is_empty() && !i.is_empty() => Ok((n.to_string(), i.to_string())),
            _ => Err(exit::usage(format!(
                "--bus `{s}`: give NAME=IFACE, a bus name of the signal map and the interface it was recorded on (e.g. --bus vehicle=vcan0)"
            ))),
        })
        .collect()
}

/// The vehicle and reader for a command: `vehicle` by name or file (with `--config` and no
/// `--vehicle`, the configuration's vehicle), the column map `inputs`, and the signal map of
/// `--config` (default the built-in one) with `--bus` applied.
pub fn setup(
    vehicle: Option<&str>,
    inputs: Option<&str>,
    can: &CanInputArgs,
) -> anyhow::Result<(Vehicle, Reader)> {
    let config = match &can.config {
        Some(p) => Some(resolve::config(p)?),
        None => None,
    };
    let vehicle = match (vehicle, &config) {
        (None, Some(c)) => c.vehicle.clone(),
        _ => resolve::vehicle(vehicle)?,
    };
    let columns = resolve::column_map(inputs)?;
    let renames = parse_bus(&can.bus)?;
    if config.is_none() && renames.is_empty() {
        let can_map = SignalMap::builtin(&vehicle);
        return Ok((
            vehicle,
            Reader {
                columns,
                can: can_map,
                format: can.format,
            },
        ));
    }
    let mut map = match config {
        Some(c) => (*c.map).clone(),
        None => crate::config::daemon::builtin_map(&vehicle)?,
    };
    map.set_vehicle(&vehicle);
    if !renames.is_empty() {
        map = map
            .with_interfaces(&renames)
            .map_err(|e| exit::usage(format!("--bus: {e}")))?;
        for b in &map.buses {
            say::note(format!(
                "bus {} read from interface {}",
                b.name, b.interface
            ));
        }
    }
    Ok((
        vehicle,
        Reader {
            columns,
            can: SignalMap::given(map),
            format: can.format,
        },
    ))
}

/// At most one input may be `-`.
pub fn one_stdin(files: &[std::path::PathBuf]) -> anyhow::Result<()> {
    if files.iter().filter(|f| io::is_stdio(f)).count() > 1 {
        return Err(exit::usage(
            "`-` (standard input) is given more than once; it can be read only once",
        ));
    }
    Ok(())
}

/// Reads one input into a trace and prints its warnings. `-` is standard input.
pub fn trace(path: &Path, r: &Reader, vehicle: &Vehicle) -> anyhow::Result<Trace> {
    let trace = read(path, r, vehicle)?;
    say_all(&messages(&trace));
    Ok(trace)
}

/// Reads one input into a trace, printing nothing (a worker thread's read: its messages are
/// said later, in input order, with [`messages`] and [`say_all`]). `-` is standard input.
pub fn read(path: &Path, r: &Reader, vehicle: &Vehicle) -> anyhow::Result<Trace> {
    let trace = if io::is_stdio(path) {
        let bytes = io::read_all(path, MAX_STDIN_BYTES)?;
        let format = match r.format {
            InputFormat::Csv => FileFormat::Csv,
            InputFormat::Candump => FileFormat::Candump,
            InputFormat::Parquet => return Err(parquet_is_no_input()),
            InputFormat::Auto => format_by_content(&bytes[..bytes.len().min(4096)]),
        };
        let mut t = load_trace_from(
            &bytes[..],
            "standard input",
            format,
            &r.columns,
            vehicle,
            Some(&r.can),
        )?;
        t.notes
            .insert(0, format!("standard input read as {format:?}"));
        t
    } else {
        let format = match r.format {
            InputFormat::Auto => None,
            InputFormat::Csv => Some(FileFormat::Csv),
            InputFormat::Candump => Some(FileFormat::Candump),
            InputFormat::Parquet => return Err(parquet_is_no_input()),
        };
        match format {
            None => load_trace_with(path, &r.columns, vehicle, Some(&r.can))?,
            Some(format) => load_trace_from(
                io::open_input(path)?,
                &path.display().to_string(),
                format,
                &r.columns,
                vehicle,
                Some(&r.can),
            )?,
        }
    };
    log_read(&trace, trace.span());
    Ok(trace)
}

/// The debug line for an input read: its name, rows, warnings and the span of its speed
/// samples (given, as a trace replayed while read no longer holds them all).
pub(crate) fn log_read(trace: &Trace, span_s: Option<(f64, f64)>) {
    tracing::debug!(
        file = %trace.origin,
        rows = trace.rows,
        warnings = trace.warning_count,
        span_s = ?span_s,
        "input read"
    );
}

fn parquet_is_no_input() -> anyhow::Error {
    exit::usage("--format parquet names what replay --out-dir writes; inputs are CSV or candump logs (--format auto|csv|candump)")
}

/// Something to tell the user about an input.
#[derive(Debug, Clone, PartialEq)]
pub enum Said {
    /// Through [`say::note`] (`-v`).
    Note(String),
    /// Through [`say::warn`].
    Warning(String),
}

/// The notes and warnings of a trace, with a count of those not kept.
pub fn messages(trace: &Trace) -> Vec<Said> {
    let mut out: Vec<Said> = trace.notes.iter().cloned().map(Said::Note).collect();
    if let Some(m) = &trace.fuel_from_maf {
        out.push(Said::Warning(m.clone()));
    }
    out.extend(trace.warnings.iter().cloned().map(Said::Warning));
    if trace.warning_count > trace.warnings.len() {
        out.push(Said::Warning(format!(
            "{}: {} more problems not shown",
            trace.origin,
            trace.warning_count - trace.warnings.len()
        )));
    }
    out
}

/// Says each message through [`say`].
pub fn say_all(msgs: &[Said]) {
    for m in msgs {
        match m {
            Said::Note(n) => say::note(n),
            Said::Warning(w) => say::warn(w),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bus_pairs_parse_and_bad_ones_are_usage_errors() {
        let p = parse_bus(&["vehicle=vcan0".into()]).unwrap();
        assert_eq!(p, vec![("vehicle".to_string(), "vcan0".to_string())]);
        for bad in ["vehicle", "=vcan0", "vehicle="] {
            let e = parse_bus(&[bad.to_string()]).unwrap_err();
            assert_eq!(exit::code_of(&e), 2, "{bad}");
        }
        let map = crate::config::daemon::Config::builtin(None).unwrap().map;
        let m = map
            .with_interfaces(&[("vehicle".into(), "vcan0".into())])
            .unwrap();
        assert_eq!(m.bus_for_interface("vcan0"), Some(0));
        let e = map
            .with_interfaces(&[("powertrain".into(), "vcan0".into())])
            .unwrap_err();
        assert!(
            e.contains("vehicle") && e.contains("instrumentation"),
            "{e}"
        );
        assert!(map
            .with_interfaces(&[("vehicle".into(), "can1".into())])
            .is_err());
    }
}
