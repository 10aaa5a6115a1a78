//! The input options that replay, diagnose, calibrate and watch share (the signal map, the
//! interface mapping, the input format): one definition, flattened into each command's
//! arguments. Its own file so that the commands' files and the top-level argument list do not
//! import each other.

use std::path::PathBuf;

/// The format of an input file: by extension (`.log` candump, else CSV) or, for standard input,
/// by content (candump lines start with `(` and a time stamp).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum InputFormat {
    /// `.log` is a candump log, anything else CSV; `-` is recognised by its first line. A CSV
    /// whose header is an OBD app's long format (`SECONDS;PID;VALUE;UNITS`) read without
    /// --inputs uses the built-in car-scanner map.
    #[default]
    Auto,
    /// Canonical CSV, or any layout with --inputs.
    Csv,
    /// A candump log (`candump -L` format).
    Candump,
    /// Not an input: with `replay --out-dir`, `--format csv|parquet` names the format of the
    /// streams written (inputs are then recognised by extension or content).
    Parquet,
}

/// What the candump inputs of replay, diagnose and calibrate are read with.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct CanInputArgs {
    /// Signal map for candump logs (config/fueltwin.toml layout); default the built-in one.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A bus of the signal map was recorded on another interface: NAME=IFACE, e.g.
    /// `--bus vehicle=vcan0 --bus instrumentation=vcan1` (as canplayer maps interfaces);
    /// repeat for several.
    #[arg(long = "bus", value_name = "NAME=IFACE")]
    pub bus: Vec<String>,
    /// Input format: auto (by extension; standard input by its first line), csv or candump.
    #[arg(long, value_enum, default_value = "auto")]
    pub format: InputFormat,
}

/// How many trips run at once, for the commands that take many (replay, diagnose, calibrate).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct JobsArgs {
    /// Trips run at once (default: the number of cores); the results are the same for any
    /// number. With one CSV file and 2 or more, `replay` reads it on a thread of its own
    /// beside the model's; `-j 1` keeps everything on one thread.
    #[arg(short = 'j', long = "jobs", value_name = "N")]
    pub jobs: Option<usize>,
}
