//! Streaming reader and writer for the `candump -L` log format, the one `canplayer` replays:
//!
//! ```text
//! (1436509052.249713) vcan0 123#DEADBEEF          classic, 11-bit id
//! (1436509052.249713) vcan0 12345678#DEADBEEF     classic, 29-bit id (8 hex digits)
//! (1436509052.249713) vcan0 123##1DEADBEEF        CAN FD, flags nibble after "##"
//! (1436509052.249713) vcan0 123#R  /  123#R5      remote frame, optional length
//! (1436509052.249713) vcan0 20000080#0000000000000000   error frame (CAN_ERR_FLAG in the id)
//! (1436509052.249713) vcan0 123#1122334455667788_C      classic 8 bytes with raw DLC 12
//! (1.000000) can0 123#11 R                        newer candump: direction flag R or T
//! ```
//!
//! Reading is line by line with a bounded line length: a line longer than the limit is
//! skipped (and reported) without being stored, so a corrupt or hostile file cannot make the
//! reader allocate without bound. Every bad line becomes one error naming its line number and
//! what was wrong, and reading goes on with the next line. Parsing a line allocates nothing;
//! interface names are interned once and records carry a small [`InterfaceId`](crate::can::InterfaceId).
//!
//! The writer prints the canonical form (6 fractional digits, upper-case hex, single spaces),
//! so reading and writing a line candump wrote gives the same line back. Input that candump
//! would not write (lower-case hex, `.` between data bytes, `R0`, several spaces, fewer
//! fractional digits, zero-padded seconds below 10^9) is accepted and normalised.
//!
//! By concern: `parse` (one line into its parts, allocation-free), `reader` (bounded lines and
//! records with interned interface names), `writer` (the canonical form), and here the limits
//! and the error a bad line gives.

use std::io;

use thiserror::Error;

use super::frame::FrameError;

mod fast;
mod parse;
mod reader;
#[cfg(test)]
mod tests;
mod writer;

pub use parse::{parse_frame, parse_line, ParsedLine};
pub use reader::{CandumpReader, LineReader};
pub use writer::CandumpWriter;

/// Default longest line, in bytes without the newline. A 64-byte FD frame with a long
/// interface name and a direction flag is under 250 bytes.
pub const MAX_LINE_LEN: usize = 4096;
/// Longest interface name accepted (Linux allows 15 characters; other tools more).
pub const MAX_INTERFACE_LEN: usize = 64;
/// Most distinct interface names one reader interns before it reports an error.
pub const MAX_INTERFACES: usize = 256;

/// What was wrong with one line of a candump log.
#[derive(Debug, Error)]
pub enum CandumpErrorKind {
    /// The line exceeded the reader's limit; it was skipped unread.
    #[error("line longer than {max} bytes")]
    LineTooLong {
        /// The limit in bytes.
        max: usize,
    },
    /// The line does not start with `(`.
    #[error("missing time stamp: a line starts with '(seconds.micros)'")]
    MissingTimestamp,
    /// The time stamp is not `digits[.digits]` closed by `)`, or is out of range.
    #[error("bad time stamp: {0}")]
    BadTimestamp(&'static str),
    /// No interface name after the time stamp.
    #[error("missing interface name after the time stamp")]
    MissingInterface,
    /// The interface name is too long or not printable ASCII.
    #[error("bad interface name: {0}")]
    BadInterface(&'static str),
    /// More distinct interface names than the reader keeps.
    #[error("more than {max} distinct interface names")]
    TooManyInterfaces {
        /// The limit.
        max: usize,
    },
    /// No `id#data` after the interface name.
    #[error("missing frame after the interface name")]
    MissingFrame,
    /// The identifier is not 3 or 8 hex digits, or out of range.
    #[error("bad CAN id: {0}")]
    BadId(&'static str),
    /// A character in the payload that is not a hex digit.
    #[error("bad hex digit {found:?} in the data")]
    BadHexDigit {
        /// The offending character.
        found: char,
    },
    /// The payload has an odd number of hex digits.
    #[error("odd number of hex digits in the data")]
    OddHexDigits,
    /// More payload than the frame kind carries.
    #[error("too many data bytes: {len}, at most {max} in a {kind} frame")]
    TooManyDataBytes {
        /// Bytes found (counting up to the first byte past the limit).
        len: usize,
        /// Bytes allowed.
        max: usize,
        /// "classic", "CAN FD" or "error".
        kind: &'static str,
    },
    /// The CAN FD flags after `##` are missing or not one hex digit.
    #[error("missing or bad CAN FD flags digit after '##'")]
    BadFdFlags,
    /// The length after `R` is not 0..=8.
    #[error("bad remote frame length (expected R, or R followed by 0..8)")]
    BadRemoteLength,
    /// The raw DLC after `_` is not 9..=F, or the frame does not have 8 data bytes.
    #[error("bad raw DLC after '_' (only _9.._F after exactly 8 data bytes)")]
    BadRawDlc,
    /// Something other than a direction flag (`R` or `T`) after the frame.
    #[error("unexpected text after the frame: {0:?}")]
    TrailingText(String),
    /// The frame could not be built (should not happen after the checks above).
    #[error("{0}")]
    Frame(#[from] FrameError),
    /// Reading failed; the reader stops after this.
    #[error("read error: {0}")]
    Io(#[from] io::Error),
}

/// A bad line of a candump log: which line (1-based) and what was wrong with it.
#[derive(Debug, Error)]
#[error("candump line {line}: {kind}")]
pub struct CandumpError {
    /// 1-based line number in the input.
    pub line: u64,
    /// What was wrong.
    pub kind: CandumpErrorKind,
}
