//! `fueltwin decode --dbc D FILE`: a candump log printed line for line as `cantools decode`
//! (cantools 45.1.0) prints it, so the two can be compared with `diff`.
//!
//! Every input line is printed as it is (without `\r`/`\n` at its ends). A line cantools takes
//! for a frame gets ` ::` and the decoded message appended, in the default multi-line form:
//!
//! ```text
//! (1.000000) vcan0 1F0#8123456789ABCDEF ::
//! ExampleMessage(
//!     Enable: Enabled,
//!     AverageRadius: 0.0 m,
//!     Temperature: 232.34 degK
//! )
//! ```
//!
//! or, with `single_line`, `(1.000000) vcan0 1F0#... :: ExampleMessage(Enable: Enabled, ...)`.
//! Choice names print bare (cantools 45 prints `str()` of the named value, no quotes), numbers as
//! Python prints them (an integer when factor and offset are whole, else a float), units after
//! a space when the DBC gives one. The messages for frames that do not decode are cantools':
//! ` :: Unknown frame id 291 (0x123)`, ` :: Wrong data size: 4 instead of 8 bytes`,
//! ` :: expected multiplexer id 0 or 1, but got 5`. Lines that are not frames to cantools
//! (error frames, comments, `_` raw DLC forms, lower-case ids, trailing blanks) print alone.
//!
//! Known differences: a line longer than 64 KiB is skipped (cantools would print it); a time
//! stamp that makes cantools crash (`(1.2.3)`) prints as a plain line; a lone `\r` inside a
//! line does not split it (Python's universal newlines would).

use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Write};
use std::path::Path;

use anyhow::Context;

use super::candump::LineReader;
use super::cantools_line::{match_line, CantoolsFrame};
use super::dbc::{Dbc, FrameProblem, MessageDef};
use super::frame::{CANFD_MAX_LEN, CAN_EFF_MASK, CAN_SFF_MASK};
use super::pyfmt;
use super::signal::{SignalValue, ValueType};

/// Longest line `decode` reads; longer ones are skipped and counted in
/// [`DecodeStats::skipped_long_lines`].
pub const DECODE_MAX_LINE_LEN: usize = 64 * 1024;

/// Counts from one `decode` run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct DecodeStats {
    /// Lines read.
    pub lines: u64,
    /// Lines cantools takes for CAN frames.
    pub frames: u64,
    /// Frames decoded into a message.
    pub decoded: u64,
    /// Frames whose id is not in the DBC.
    pub unknown_ids: u64,
    /// Frames of a known id that did not decode (wrong length, unknown multiplexer value).
    pub errors: u64,
    /// Lines that are not frames (printed as they are).
    pub other_lines: u64,
    /// Lines over [`DECODE_MAX_LINE_LEN`], skipped.
    pub skipped_long_lines: u64,
}

/// How to print.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeOptions {
    /// cantools' `--single-line`.
    pub single_line: bool,
    /// cantools' `--no-decode-choices`: numbers instead of value-table names.
    pub no_choices: bool,
}

/// Decodes the candump log `log` (`-` for standard input) with the DBC `dbc` and prints it
/// to `out` in `cantools decode`'s default (multi-line) format.
pub fn decode_log(dbc: &Path, log: &Path, out: &mut dyn Write) -> anyhow::Result<DecodeStats> {
    decode_log_with(dbc, log, out, DecodeOptions::default())
}

/// [`decode_log`] with options. An unreadable DBC or log is an I/O failure (exit 4), a broken
/// DBC a usage failure (2); a write error stays an `io::Error` in the chain, so a closed pipe
/// (`| head -1`) ends the command quietly.
pub fn decode_log_with(
    dbc: &Path,
    log: &Path,
    out: &mut dyn Write,
    options: DecodeOptions,
) -> anyhow::Result<DecodeStats> {
    use crate::exit;
    let db = Dbc::from_file(dbc).map_err(|e| match e {
        super::dbc::DbcLoadError::Read { .. } => exit::io(e.to_string()),
        _ => exit::usage(e.to_string()),
    })?;
    if log == Path::new("-") {
        let stdin = io::stdin();
        decode_stream(&db, stdin.lock(), out, options).context("decoding standard input")
    } else {
        let file =
            File::open(log).map_err(|e| exit::io(format!("cannot open {}: {e}", log.display())))?;
        decode_stream(&db, BufReader::new(file), out, options)
            .with_context(|| format!("decoding {}", log.display()))
    }
}

/// Decodes a candump log from any reader (see [`decode_log`]).
pub fn decode_stream<R: BufRead>(
    db: &Dbc,
    input: R,
    out: &mut dyn Write,
    options: DecodeOptions,
) -> io::Result<DecodeStats> {
    let mut out = BufWriter::new(out);
    let mut lines = LineReader::with_max_len(input, DECODE_MAX_LINE_LEN);
    let mut stats = DecodeStats::default();
    let mut buf: Vec<u8> = Vec::with_capacity(1024);
    let mut values: Vec<Option<SignalValue>> = vec![None; db.max_signals()];
    while let Some(next) = lines.next_line() {
        stats.lines += 1;
        let line = match next {
            Ok((_, line)) => line,
            Err(e) => match e.kind {
                super::candump::CandumpErrorKind::LineTooLong { .. } => {
                    stats.skipped_long_lines += 1;
                    continue;
                }
                super::candump::CandumpErrorKind::Io(io_err) => return Err(io_err),
                _ => continue,
            },
        };
        let line = strip_cr_lf(line);
        buf.clear();
        buf.extend_from_slice(line);
        match match_line(line) {
            None => stats.other_lines += 1,
            Some(frame) => {
                stats.frames += 1;
                buf.extend_from_slice(b" ::");
                format_frame(db, &frame, options, &mut values, &mut buf, &mut stats);
            }
        }
        buf.push(b'\n');
        out.write_all(&buf)?;
    }
    out.flush()?;
    Ok(stats)
}

fn strip_cr_lf(mut s: &[u8]) -> &[u8] {
    while let [b'\r' | b'\n', rest @ ..] = s {
        s = rest;
    }
    while let [rest @ .., b'\r' | b'\n'] = s {
        s = rest;
    }
    s
}

/// cantools' `get_message_by_frame_id`: an id above 0x7FF is looked up as extended, any other
/// as standard, whatever the number of digits in the log.
fn lookup(db: &Dbc, id: u128) -> Option<&MessageDef> {
    if id > u128::from(CAN_EFF_MASK) {
        None
    } else if id > u128::from(CAN_SFF_MASK) {
        db.message(id as u32, true)
    } else {
        db.message(id as u32, false)
    }
}

fn format_frame(
    db: &Dbc,
    frame: &CantoolsFrame<'_>,
    options: DecodeOptions,
    values: &mut [Option<SignalValue>],
    buf: &mut Vec<u8>,
    stats: &mut DecodeStats,
) {
    let Some(message) = lookup(db, frame.id) else {
        stats.unknown_ids += 1;
        let _ = write!(buf, " Unknown frame id {} (0x{:x})", frame.id, frame.id);
        return;
    };
    let len = frame.data_hex.len() / 2;
    if len != message.size_bytes {
        stats.errors += 1;
        let _ = write!(
            buf,
            " Wrong data size: {} instead of {} bytes",
            len, message.size_bytes
        );
        return;
    }
    // Equal to the DBC length, so at most 64 bytes.
    let mut data = [0u8; CANFD_MAX_LEN];
    for (k, pair) in frame
        .data_hex
        .chunks_exact(2)
        .enumerate()
        .take(CANFD_MAX_LEN)
    {
        data[k] = (hex(pair[0]) << 4) | hex(pair[1]);
    }
    let decoded = message.decode_to_slice(&data[..len], values);
    if let Some(FrameProblem::UnknownMuxValue { switch, value }) = decoded.problem {
        stats.errors += 1;
        buf.extend_from_slice(b" expected multiplexer id ");
        let ids = message.multiplexor_values(switch);
        for (k, v) in ids.iter().enumerate() {
            if k > 0 {
                buf.extend_from_slice(if k + 1 == ids.len() { b" or " } else { b", " });
            }
            let _ = write!(buf, "{v}");
        }
        let _ = write!(buf, ", but got {value}");
        return;
    }
    stats.decoded += 1;
    if options.single_line {
        buf.push(b' ');
        buf.extend_from_slice(message.name.as_bytes());
        buf.push(b'(');
    } else {
        buf.push(b'\n');
        buf.extend_from_slice(message.name.as_bytes());
        buf.extend_from_slice(b"(\n");
    }
    let mut first = true;
    for &i in message.display_order() {
        let i = usize::from(i);
        let Some(value) = values.get(i).copied().flatten() else {
            continue;
        };
        if !first {
            buf.extend_from_slice(if options.single_line { b", " } else { b",\n" });
        }
        first = false;
        if !options.single_line {
            buf.extend_from_slice(b"    ");
        }
        let signal = &message.signals[i];
        buf.extend_from_slice(signal.name.as_bytes());
        buf.extend_from_slice(b": ");
        if let Some(name) = (!options.no_choices)
            .then(|| signal.choice(value.raw))
            .flatten()
        {
            buf.extend_from_slice(name.as_bytes());
            continue;
        }
        let integer = matches!(signal.value_type, ValueType::Unsigned | ValueType::Signed);
        match signal.exact_integer(value.raw).filter(|_| integer) {
            Some(v) => pyfmt::write_int(buf, v),
            None => pyfmt::write_float(buf, value.physical),
        }
        if !signal.unit.is_empty() {
            buf.push(b' ');
            buf.extend_from_slice(signal.unit.as_bytes());
        }
    }
    if options.single_line {
        buf.push(b')');
    } else {
        buf.extend_from_slice(b"\n)");
    }
}

#[inline]
fn hex(b: u8) -> u8 {
    match b {
        b'0'..=b'9' => b - b'0',
        b'a'..=b'f' => b - b'a' + 10,
        b'A'..=b'F' => b - b'A' + 10,
        _ => 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DBC: &str = r#"VERSION ""

NS_ :

BS_:

BU_: A B

BO_ 496 ExampleMessage: 8 A
 SG_ Enable : 7|1@0+ (1,0) [0|0] "-" B
 SG_ AverageRadius : 6|6@0+ (0.1,0) [0|5] "m" B
 SG_ Temperature : 0|12@0- (0.01,250) [229.53|270.47] "degK" B
 SG_ Big : 39|32@0+ (1e-7,0) [0|0] "" B

BO_ 2147488310 ExtMux: 8 A
 SG_ Mux M : 0|4@1+ (1,0) [0|15] "" B
 SG_ ChanA m0 : 8|16@1- (0.1,0) [-3276.8|3276.7] "degC" B
 SG_ ChanB m1 : 8|16@1+ (2,10) [0|0] "rpm" B
 SG_ Always : 56|8@1+ (1,0) [0|0] "" B

VAL_ 496 Enable 0 "Disabled" 1 "Enabled" ;
VAL_ 2147488310 Mux 0 "Zero" 1 "One";
"#;

    const LOG: &str = "(1.000000) vcan0 1F0#0000000000000000
(1.100000) vcan0 1F0#8123456789ABCDEF
(1.200000) vcan0 1F0#81234567
(1.300000) vcan0 00001236#00FF7F00000000AA
(1.400000) vcan0 00001236#01FF7F00000000AA
(1.500000) vcan0 00001236#05FF7F00000000AA
(1.700000) vcan0 123#DEADBEEF
(1.800000) vcan0 1F0#R
(2.000000) vcan0 20000080#0000000000000000
(2.100000) vcan0 1F0#0000000000000000 R
garbage line
(2.500000) vcan0 1f0#0000000000000000
";

    // Printed by `cantools decode t.dbc < t.log` (cantools 45.1.0) for the DBC and log above.
    const EXPECTED: &str = "(1.000000) vcan0 1F0#0000000000000000 ::
ExampleMessage(
    Enable: Disabled,
    AverageRadius: 0.0 m,
    Temperature: 250.0 degK,
    Big: 0.0
)
(1.100000) vcan0 1F0#8123456789ABCDEF ::
ExampleMessage(
    Enable: Enabled,
    AverageRadius: 0.0 m,
    Temperature: 232.34 degK,
    Big: 230.97379669999998
)
(1.200000) vcan0 1F0#81234567 :: Wrong data size: 4 instead of 8 bytes
(1.300000) vcan0 00001236#00FF7F00000000AA ::
ExtMux(
    Mux: Zero,
    ChanA: 3276.7000000000003 degC,
    Always: 170
)
(1.400000) vcan0 00001236#01FF7F00000000AA ::
ExtMux(
    Mux: One,
    ChanB: 65544 rpm,
    Always: 170
)
(1.500000) vcan0 00001236#05FF7F00000000AA :: expected multiplexer id 0 or 1, but got 5
(1.700000) vcan0 123#DEADBEEF :: Unknown frame id 291 (0x123)
(1.800000) vcan0 1F0#R :: Wrong data size: 0 instead of 8 bytes
(2.000000) vcan0 20000080#0000000000000000
(2.100000) vcan0 1F0#0000000000000000 R ::
ExampleMessage(
    Enable: Disabled,
    AverageRadius: 0.0 m,
    Temperature: 250.0 degK,
    Big: 0.0
)
garbage line
(2.500000) vcan0 1f0#0000000000000000
";

    fn run(options: DecodeOptions) -> (String, DecodeStats) {
        let db = Dbc::from_text(DBC, "t.dbc").unwrap();
        let mut out = Vec::new();
        let stats = decode_stream(&db, LOG.as_bytes(), &mut out, options).unwrap();
        (String::from_utf8(out).unwrap(), stats)
    }

    #[test]
    fn multi_line_output_matches_cantools() {
        let (text, stats) = run(DecodeOptions::default());
        assert_eq!(text, EXPECTED);
        assert_eq!(
            stats,
            DecodeStats {
                lines: 12,
                frames: 9,
                decoded: 5,
                unknown_ids: 1,
                errors: 3,
                other_lines: 3,
                skipped_long_lines: 0,
            }
        );
    }

    #[test]
    fn single_line_output_matches_cantools() {
        let (text, _) = run(DecodeOptions {
            single_line: true,
            no_choices: false,
        });
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[1],
            "(1.100000) vcan0 1F0#8123456789ABCDEF :: ExampleMessage(Enable: Enabled, \
             AverageRadius: 0.0 m, Temperature: 232.34 degK, Big: 230.97379669999998)"
        );
        assert_eq!(
            lines[4],
            "(1.400000) vcan0 00001236#01FF7F00000000AA :: ExtMux(Mux: One, ChanB: 65544 rpm, Always: 170)"
        );
    }

    #[test]
    fn no_choices_prints_numbers() {
        let (text, _) = run(DecodeOptions {
            single_line: true,
            no_choices: true,
        });
        // cantools -s -c prints the unit "-" of Enable after the number.
        assert!(
            text.contains("ExampleMessage(Enable: 1 -, AverageRadius"),
            "{text}"
        );
    }

    #[test]
    fn crlf_and_missing_final_newline() {
        let db = Dbc::from_text(DBC, "t.dbc").unwrap();
        let mut out = Vec::new();
        let input = b"(1.0) vcan0 123#00\r\n(1.0) vcan0 124#00";
        let stats = decode_stream(&db, &input[..], &mut out, DecodeOptions::default()).unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "(1.0) vcan0 123#00 :: Unknown frame id 291 (0x123)\n\
             (1.0) vcan0 124#00 :: Unknown frame id 292 (0x124)\n"
        );
        assert_eq!(stats.unknown_ids, 2);
    }
}
