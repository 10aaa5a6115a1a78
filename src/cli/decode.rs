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

/// Runs `decode`.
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
    drop(out);
    if stats.errors > 0 || stats.unknown_ids > 0 {
        eprintln!(
            "{}: {} frames, {} decoded, {} unknown ids, {} frames that did not match their message",
            a.file.display(),
            stats.frames,
            stats.decoded,
            stats.unknown_ids,
            stats.errors
        );
    }
    Ok(())
}
