//! `fueltwin decode`: a candump log decoded line for line as `cantools decode` prints it, so the
//! two can be diffed.

use std::path::PathBuf;

use crate::can::decode_cmd::{decode_log_with, DecodeOptions};

/// `fueltwin decode`.
#[derive(Debug, clap::Args)]
pub struct DecodeArgs {
    /// DBC file.
    #[arg(long)]
    pub dbc: PathBuf,
    /// candump log (`candump -L` format); `-` reads standard input.
    pub file: PathBuf,
    /// One line per frame, as `cantools decode --single-line`.
    #[arg(long)]
    pub single_line: bool,
    /// Print raw numbers instead of value-table names, as `cantools decode --no-decode-choices`.
    #[arg(long)]
    pub no_decode_choices: bool,
}

/// Runs `decode`. Output goes through a locked, buffered standard output with explicit writes,
/// so a closed pipe is a `BrokenPipe` error (a quiet exit 0), never a panic. A log in which no
/// line is a CAN frame exits 3 after printing its lines, as cantools would print them.
pub fn run(a: &DecodeArgs) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let stats = decode_log_with(
        &a.dbc,
        &a.file,
        &mut out,
        DecodeOptions {
            single_line: a.single_line,
            no_choices: a.no_decode_choices,
        },
    )?;
    std::io::Write::flush(&mut out)
        .map_err(|e| crate::cli::io::write_error(std::path::Path::new("-"), e))?;
    drop(out);
    let name = crate::cli::io::name(&a.file, true);
    if stats.frames == 0 {
        return Err(crate::cli::exit::data(format!(
            "{name}: nothing usable: {} line{} read, none of them a candump frame (`(TIME) IFACE ID#DATA`); is it a `candump -L` log?",
            stats.lines,
            if stats.lines == 1 { "" } else { "s" }
        )));
    }
    if stats.errors > 0 || stats.unknown_ids > 0 {
        crate::cli::say::warn(format!(
            "{name}: {} frames, {} decoded, {} unknown ids, {} frames that did not match their message",
            stats.frames, stats.decoded, stats.unknown_ids, stats.errors
        ));
    }
    Ok(())
}
