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
//! interface names are interned once and records carry a small [`InterfaceId`].
//!
//! The writer prints the canonical form (6 fractional digits, upper-case hex, single spaces),
//! so reading and writing a line candump wrote gives the same line back. Input that candump
//! would not write (lower-case hex, `.` between data bytes, `R0`, several spaces, fewer
//! fractional digits, zero-padded seconds below 10^9) is accepted and normalised.

use std::io::{self, BufRead, Write};

use thiserror::Error;

use super::frame::{
    CanFrame, Direction, FrameError, InterfaceId, LogRecord, CANFD_MAX_LEN, CAN_EFF_MASK,
    CAN_ERR_FLAG, CAN_MAX_LEN, CAN_SFF_MASK,
};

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

/// A line of a candump log split into its parts, borrowing the interface name from the line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParsedLine<'a> {
    /// Time stamp in microseconds (digits past the sixth are dropped).
    pub timestamp_us: u64,
    /// Interface name as written.
    pub interface: &'a str,
    /// The frame.
    pub frame: CanFrame,
    /// The direction flag, if present.
    pub direction: Option<Direction>,
}

/// Parses one line (without its newline; a trailing `\r` and surrounding blanks are ignored).
///
/// This is the allocation-free core of [`CandumpReader`]; it is public for callers that keep
/// the raw line too (e.g. `decode`, which prints it).
pub fn parse_line(line: &[u8]) -> Result<ParsedLine<'_>, CandumpErrorKind> {
    let line = trim(line);
    let mut cur = Cursor { s: line, i: 0 };
    if !cur.eat(b'(') {
        return Err(CandumpErrorKind::MissingTimestamp);
    }
    let timestamp_us = parse_timestamp(&mut cur)?;
    if !cur.skip_blanks() {
        return Err(CandumpErrorKind::MissingInterface);
    }
    let iface_bytes = cur.token();
    if iface_bytes.is_empty() {
        return Err(CandumpErrorKind::MissingInterface);
    }
    if iface_bytes.len() > MAX_INTERFACE_LEN {
        return Err(CandumpErrorKind::BadInterface("longer than 64 characters"));
    }
    if !iface_bytes.iter().all(|b| b.is_ascii_graphic()) {
        return Err(CandumpErrorKind::BadInterface("not printable ASCII"));
    }
    // All bytes are ASCII, so this cannot fail.
    let interface = std::str::from_utf8(iface_bytes)
        .map_err(|_| CandumpErrorKind::BadInterface("not UTF-8"))?;
    if !cur.skip_blanks() {
        return Err(CandumpErrorKind::MissingFrame);
    }
    let frame_text = cur.token();
    let frame = parse_frame(frame_text)?;
    let direction = if cur.skip_blanks() {
        match cur.rest() {
            b"R" => Some(Direction::Rx),
            b"T" => Some(Direction::Tx),
            other => {
                return Err(CandumpErrorKind::TrailingText(
                    String::from_utf8_lossy(other).into_owned(),
                ))
            }
        }
    } else {
        None
    };
    Ok(ParsedLine {
        timestamp_us,
        interface,
        frame,
        direction,
    })
}

fn trim(mut s: &[u8]) -> &[u8] {
    while let [first, rest @ ..] = s {
        if first.is_ascii_whitespace() {
            s = rest;
        } else {
            break;
        }
    }
    while let [rest @ .., last] = s {
        if last.is_ascii_whitespace() {
            s = rest;
        } else {
            break;
        }
    }
    s
}

struct Cursor<'a> {
    s: &'a [u8],
    i: usize,
}

impl<'a> Cursor<'a> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    fn eat(&mut self, b: u8) -> bool {
        if self.peek() == Some(b) {
            self.i += 1;
            true
        } else {
            false
        }
    }

    /// Skips spaces and tabs; true if at least one was skipped and text follows.
    fn skip_blanks(&mut self) -> bool {
        let start = self.i;
        while matches!(self.peek(), Some(b' ' | b'\t')) {
            self.i += 1;
        }
        self.i > start && self.i < self.s.len()
    }

    /// The run of non-blank bytes from here.
    fn token(&mut self) -> &'a [u8] {
        let start = self.i;
        while let Some(b) = self.peek() {
            if b == b' ' || b == b'\t' {
                break;
            }
            self.i += 1;
        }
        &self.s[start..self.i]
    }

    fn rest(&self) -> &'a [u8] {
        &self.s[self.i.min(self.s.len())..]
    }
}

fn parse_timestamp(cur: &mut Cursor<'_>) -> Result<u64, CandumpErrorKind> {
    let mut secs: u64 = 0;
    let mut int_digits = 0usize;
    while let Some(b @ b'0'..=b'9') = cur.peek() {
        secs = secs
            .checked_mul(10)
            .and_then(|v| v.checked_add(u64::from(b - b'0')))
            .ok_or(CandumpErrorKind::BadTimestamp("seconds out of range"))?;
        int_digits += 1;
        cur.i += 1;
    }
    if int_digits == 0 {
        return Err(CandumpErrorKind::BadTimestamp("no digits before the point"));
    }
    let mut micros: u64 = 0;
    if cur.eat(b'.') {
        let mut frac_digits = 0usize;
        while let Some(b @ b'0'..=b'9') = cur.peek() {
            if frac_digits < 6 {
                micros = micros * 10 + u64::from(b - b'0');
            }
            frac_digits += 1;
            cur.i += 1;
        }
        if frac_digits == 0 {
            return Err(CandumpErrorKind::BadTimestamp("no digits after the point"));
        }
        if frac_digits > 9 {
            return Err(CandumpErrorKind::BadTimestamp(
                "more than 9 fractional digits",
            ));
        }
        for _ in frac_digits..6 {
            micros *= 10;
        }
    }
    if !cur.eat(b')') {
        return Err(CandumpErrorKind::BadTimestamp(
            "expected ')' after seconds.micros",
        ));
    }
    secs.checked_mul(1_000_000)
        .and_then(|v| v.checked_add(micros))
        .ok_or(CandumpErrorKind::BadTimestamp("seconds out of range"))
}

#[inline]
fn hex_val(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'A'..=b'F' => Some(b - b'A' + 10),
        b'a'..=b'f' => Some(b - b'a' + 10),
        _ => None,
    }
}

fn bad_hex(b: u8) -> CandumpErrorKind {
    CandumpErrorKind::BadHexDigit {
        found: char::from(b),
    }
}

/// Parses `id#...` (the frame part of a line).
pub fn parse_frame(text: &[u8]) -> Result<CanFrame, CandumpErrorKind> {
    let Some(hash) = text.iter().position(|&b| b == b'#') else {
        return Err(CandumpErrorKind::BadId("no '#' after the id"));
    };
    let id_text = &text[..hash];
    let mut id: u32 = 0;
    for &b in id_text {
        let v = hex_val(b).ok_or(CandumpErrorKind::BadId("not a hex number"))?;
        // Digits past the eighth shift out; such ids are rejected by length below.
        id = (id << 4) | u32::from(v);
    }
    let body = &text[hash + 1..];
    match id_text.len() {
        3 => {
            if id > CAN_SFF_MASK {
                return Err(CandumpErrorKind::BadId("3-digit id above 7FF"));
            }
            parse_body(id, false, false, body)
        }
        8 => {
            if id & CAN_ERR_FLAG != 0 {
                if id & !(CAN_ERR_FLAG | CAN_EFF_MASK) != 0 {
                    return Err(CandumpErrorKind::BadId(
                        "error frame id with bits 30-31 set",
                    ));
                }
                parse_body(id & CAN_EFF_MASK, false, true, body)
            } else if id > CAN_EFF_MASK {
                Err(CandumpErrorKind::BadId("8-digit id above 1FFFFFFF"))
            } else {
                parse_body(id, true, false, body)
            }
        }
        0 => Err(CandumpErrorKind::BadId("empty")),
        _ => Err(CandumpErrorKind::BadId("expected 3 or 8 hex digits")),
    }
}

fn parse_body(
    id: u32,
    extended: bool,
    error: bool,
    body: &[u8],
) -> Result<CanFrame, CandumpErrorKind> {
    let mut buf = [0u8; CANFD_MAX_LEN];
    match body {
        [b'#', rest @ ..] if !error => {
            let (&flag_digit, data) = rest.split_first().ok_or(CandumpErrorKind::BadFdFlags)?;
            let flags = hex_val(flag_digit).ok_or(CandumpErrorKind::BadFdFlags)?;
            let (len, tail) = parse_hex_data(data, &mut buf, CANFD_MAX_LEN, "CAN FD")?;
            if !tail.is_empty() {
                return Err(bad_hex(tail[0]));
            }
            Ok(CanFrame::new_fd(id, extended, &buf[..len], flags)?)
        }
        [b'R', rest @ ..] if !error => {
            let (len, tail) = match rest {
                [d @ b'0'..=b'8', tail @ ..] => (d - b'0', tail),
                [b'_', ..] | [] => (0, rest),
                _ => return Err(CandumpErrorKind::BadRemoteLength),
            };
            let frame = CanFrame::new_remote(id, extended, len)?;
            match tail {
                [] => Ok(frame),
                [b'_', d] if len == 8 => raw_dlc(frame, *d),
                [b'_', ..] => Err(CandumpErrorKind::BadRawDlc),
                _ => Err(CandumpErrorKind::BadRemoteLength),
            }
        }
        _ => {
            let kind = if error { "error" } else { "classic" };
            let (len, tail) = parse_hex_data(body, &mut buf, CAN_MAX_LEN, kind)?;
            let frame = if error {
                CanFrame::new_error(id, &buf[..len])?
            } else {
                CanFrame::new_classic(id, extended, &buf[..len])?
            };
            match tail {
                [] => Ok(frame),
                [b'_', d] if len == 8 && !error => raw_dlc(frame, *d),
                [b'_', ..] => Err(CandumpErrorKind::BadRawDlc),
                [b, ..] => Err(bad_hex(*b)),
            }
        }
    }
}

fn raw_dlc(frame: CanFrame, digit: u8) -> Result<CanFrame, CandumpErrorKind> {
    match hex_val(digit) {
        Some(d @ 9..=15) => frame
            .with_raw_dlc(d)
            .map_err(|_| CandumpErrorKind::BadRawDlc),
        _ => Err(CandumpErrorKind::BadRawDlc),
    }
}

/// Reads hex byte pairs (optionally separated by '.') into `buf`, stopping at '_' or the end.
/// Returns the byte count and the unread tail.
fn parse_hex_data<'a>(
    data: &'a [u8],
    buf: &mut [u8; CANFD_MAX_LEN],
    max: usize,
    kind: &'static str,
) -> Result<(usize, &'a [u8]), CandumpErrorKind> {
    let mut len = 0usize;
    let mut i = 0usize;
    while i < data.len() {
        let b = data[i];
        if b == b'.' {
            i += 1;
            continue;
        }
        if b == b'_' {
            break;
        }
        let hi = hex_val(b).ok_or_else(|| bad_hex(b))?;
        let lo = match data.get(i + 1) {
            None => return Err(CandumpErrorKind::OddHexDigits),
            Some(&b2) => match hex_val(b2) {
                Some(v) => v,
                None if b2 == b'.' || b2 == b'_' => return Err(CandumpErrorKind::OddHexDigits),
                None => return Err(bad_hex(b2)),
            },
        };
        if len == max {
            return Err(CandumpErrorKind::TooManyDataBytes {
                len: len + 1,
                max,
                kind,
            });
        }
        buf[len] = (hi << 4) | lo;
        len += 1;
        i += 2;
    }
    Ok((len, &data[i..]))
}

/// Reads lines from a `BufRead` into one reused buffer, never holding more than `max_len`
/// bytes of a line; longer lines are consumed and reported as [`CandumpErrorKind::LineTooLong`].
pub struct LineReader<R> {
    inner: R,
    buf: Vec<u8>,
    max_len: usize,
    line_no: u64,
    done: bool,
}

impl<R: BufRead> LineReader<R> {
    /// A reader with the default limit of [`MAX_LINE_LEN`] bytes per line.
    pub fn new(inner: R) -> Self {
        Self::with_max_len(inner, MAX_LINE_LEN)
    }

    /// A reader with a limit of `max_len` bytes per line (without the newline).
    pub fn with_max_len(inner: R, max_len: usize) -> Self {
        Self {
            inner,
            buf: Vec::with_capacity(max_len.min(MAX_LINE_LEN) + 1),
            max_len,
            line_no: 0,
            done: false,
        }
    }

    /// Number of the line returned last (1-based; 0 before the first).
    pub fn line_number(&self) -> u64 {
        self.line_no
    }

    /// The next line without its `\n` (a `\r` before it is kept), with its number; `None` at
    /// the end of the input or after a read error.
    pub fn next_line(&mut self) -> Option<Result<(u64, &[u8]), CandumpError>> {
        if self.done {
            return None;
        }
        self.buf.clear();
        let mut too_long = false;
        let mut any = false;
        loop {
            let available = match self.inner.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    self.done = true;
                    self.line_no += 1;
                    return Some(Err(CandumpError {
                        line: self.line_no,
                        kind: CandumpErrorKind::Io(e),
                    }));
                }
            };
            if available.is_empty() {
                self.done = true;
                if !any {
                    return None;
                }
                break;
            }
            any = true;
            let (chunk, used, end) = match available.iter().position(|&b| b == b'\n') {
                Some(p) => (&available[..p], p + 1, true),
                None => (available, available.len(), false),
            };
            if !too_long {
                if self.buf.len() + chunk.len() > self.max_len {
                    too_long = true;
                    self.buf.clear();
                } else {
                    self.buf.extend_from_slice(chunk);
                }
            }
            self.inner.consume(used);
            if end {
                break;
            }
        }
        self.line_no += 1;
        if too_long {
            Some(Err(CandumpError {
                line: self.line_no,
                kind: CandumpErrorKind::LineTooLong { max: self.max_len },
            }))
        } else {
            Some(Ok((self.line_no, &self.buf)))
        }
    }
}

/// Iterator over the records of a candump log: one `Result` per non-blank line, so that a bad
/// line is reported and skipped rather than ending the read. Stops after an I/O error.
pub struct CandumpReader<R> {
    lines: LineReader<R>,
    interfaces: Vec<String>,
}

impl<R: BufRead> CandumpReader<R> {
    /// A reader with the default line limit ([`MAX_LINE_LEN`]).
    pub fn new(inner: R) -> Self {
        Self::with_max_line_len(inner, MAX_LINE_LEN)
    }

    /// A reader that rejects lines longer than `max_len` bytes.
    pub fn with_max_line_len(inner: R, max_len: usize) -> Self {
        Self {
            lines: LineReader::with_max_len(inner, max_len),
            interfaces: Vec::new(),
        }
    }

    /// The name behind an [`InterfaceId`] this reader handed out.
    pub fn interface_name(&self, id: InterfaceId) -> Option<&str> {
        self.interfaces.get(usize::from(id.0)).map(String::as_str)
    }

    /// All interface names seen so far, indexed by [`InterfaceId`].
    pub fn interfaces(&self) -> &[String] {
        &self.interfaces
    }

    /// Number of the line read last (1-based).
    pub fn line_number(&self) -> u64 {
        self.lines.line_number()
    }

    /// Reads the next record; `None` at the end of the input.
    pub fn read_record(&mut self) -> Option<Result<LogRecord, CandumpError>> {
        loop {
            let (line_no, line) = match self.lines.next_line()? {
                Ok(l) => l,
                Err(e) => return Some(Err(e)),
            };
            if trim(line).is_empty() {
                continue;
            }
            let parsed = match parse_line(line) {
                Ok(p) => p,
                Err(kind) => {
                    return Some(Err(CandumpError {
                        line: line_no,
                        kind,
                    }))
                }
            };
            let interface = match intern(&mut self.interfaces, parsed.interface) {
                Some(id) => id,
                None => {
                    return Some(Err(CandumpError {
                        line: line_no,
                        kind: CandumpErrorKind::TooManyInterfaces {
                            max: MAX_INTERFACES,
                        },
                    }))
                }
            };
            return Some(Ok(LogRecord {
                timestamp_us: parsed.timestamp_us,
                interface,
                frame: parsed.frame,
                direction: parsed.direction,
            }));
        }
    }
}

fn intern(names: &mut Vec<String>, name: &str) -> Option<InterfaceId> {
    if let Some(i) = names.iter().position(|n| n == name) {
        return Some(InterfaceId(i as u16));
    }
    if names.len() >= MAX_INTERFACES {
        return None;
    }
    names.push(name.to_owned());
    Some(InterfaceId((names.len() - 1) as u16))
}

impl<R: BufRead> Iterator for CandumpReader<R> {
    type Item = Result<LogRecord, CandumpError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.read_record()
    }
}

/// Longest line the writer produces: "(" 20 digits "." 6 digits ") " name(64) " " 8 digits
/// "##" flag, 128 hex digits, " R", newline.
const MAX_WRITTEN_LINE: usize = 1 + 20 + 1 + 6 + 2 + MAX_INTERFACE_LEN + 1 + 8 + 3 + 128 + 3 + 1;

/// Writes candump `-L` lines; each line is formatted in a stack buffer and written whole.
pub struct CandumpWriter<W> {
    inner: W,
}

impl<W: Write> CandumpWriter<W> {
    /// A writer over `inner` (wrap files in a `BufWriter`).
    pub fn new(inner: W) -> Self {
        Self { inner }
    }

    /// Writes one frame; `interface` must be 1..=64 printable ASCII characters.
    pub fn write_frame(
        &mut self,
        timestamp_us: u64,
        interface: &str,
        frame: &CanFrame,
        direction: Option<Direction>,
    ) -> io::Result<()> {
        let mut buf = [0u8; MAX_WRITTEN_LINE];
        let n = format_line(&mut buf, timestamp_us, interface, frame, direction)?;
        self.inner.write_all(&buf[..n])
    }

    /// Writes a record read by a [`CandumpReader`], with the interface name it resolves to.
    pub fn write_record(&mut self, record: &LogRecord, interface: &str) -> io::Result<()> {
        self.write_frame(
            record.timestamp_us,
            interface,
            &record.frame,
            record.direction,
        )
    }

    /// Flushes the underlying writer.
    pub fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.inner
    }
}

struct Out<'a> {
    buf: &'a mut [u8],
    n: usize,
}

impl Out<'_> {
    #[inline]
    fn push(&mut self, b: u8) {
        // The buffer is sized for the longest line; ignore (never reached) overflow.
        if let Some(slot) = self.buf.get_mut(self.n) {
            *slot = b;
            self.n += 1;
        }
    }

    fn push_all(&mut self, s: &[u8]) {
        for &b in s {
            self.push(b);
        }
    }

    fn push_dec(&mut self, mut v: u64, min_digits: usize) {
        let mut tmp = [0u8; 20];
        let mut i = tmp.len();
        loop {
            i -= 1;
            tmp[i] = b'0' + (v % 10) as u8;
            v /= 10;
            if v == 0 && tmp.len() - i >= min_digits {
                break;
            }
        }
        self.push_all(&tmp[i..]);
    }

    fn push_hex_digits(&mut self, v: u32, digits: u32) {
        for k in (0..digits).rev() {
            self.push(HEX_UPPER[((v >> (4 * k)) & 0xF) as usize]);
        }
    }
}

const HEX_UPPER: &[u8; 16] = b"0123456789ABCDEF";

/// Formats one candump line (with its newline) into `buf`, returning the byte count.
fn format_line(
    buf: &mut [u8; MAX_WRITTEN_LINE],
    timestamp_us: u64,
    interface: &str,
    frame: &CanFrame,
    direction: Option<Direction>,
) -> io::Result<usize> {
    if interface.is_empty()
        || interface.len() > MAX_INTERFACE_LEN
        || !interface.bytes().all(|b| b.is_ascii_graphic())
    {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("interface name {interface:?} is not 1..=64 printable ASCII characters"),
        ));
    }
    let mut out = Out { buf, n: 0 };
    out.push(b'(');
    out.push_dec(timestamp_us / 1_000_000, 1);
    out.push(b'.');
    out.push_dec(timestamp_us % 1_000_000, 6);
    out.push_all(b") ");
    out.push_all(interface.as_bytes());
    out.push(b' ');
    if frame.is_error() {
        out.push_hex_digits(frame.id() | CAN_ERR_FLAG, 8);
    } else if frame.is_extended() {
        out.push_hex_digits(frame.id(), 8);
    } else {
        out.push_hex_digits(frame.id(), 3);
    }
    out.push(b'#');
    if frame.is_remote() {
        out.push(b'R');
        if !frame.is_empty() {
            out.push(b'0' + frame.len() as u8);
        }
    } else {
        if frame.is_fd() {
            out.push(b'#');
            out.push(HEX_UPPER[usize::from(frame.fd_flags() & 0xF)]);
        }
        for &b in frame.data() {
            out.push(HEX_UPPER[usize::from(b >> 4)]);
            out.push(HEX_UPPER[usize::from(b & 0xF)]);
        }
    }
    if frame.raw_dlc() != 0 {
        out.push(b'_');
        out.push(HEX_UPPER[usize::from(frame.raw_dlc() & 0xF)]);
    }
    match direction {
        Some(Direction::Rx) => out.push_all(b" R"),
        Some(Direction::Tx) => out.push_all(b" T"),
        None => {}
    }
    out.push(b'\n');
    Ok(out.n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> ParsedLine<'_> {
        parse_line(s.as_bytes()).unwrap_or_else(|e| panic!("{s:?}: {e}"))
    }

    fn kind(s: &str) -> CandumpErrorKind {
        parse_line(s.as_bytes()).expect_err(s)
    }

    fn write_one(p: &ParsedLine<'_>) -> String {
        let mut w = CandumpWriter::new(Vec::new());
        w.write_frame(p.timestamp_us, p.interface, &p.frame, p.direction)
            .unwrap();
        String::from_utf8(w.into_inner()).unwrap()
    }

    #[test]
    fn classic_standard_frame() {
        let p = parse("(1436509052.249713) vcan0 123#DEADBEEF");
        assert_eq!(p.timestamp_us, 1_436_509_052_249_713);
        assert_eq!(p.interface, "vcan0");
        assert_eq!(p.frame.id(), 0x123);
        assert!(!p.frame.is_extended());
        assert_eq!(p.frame.data(), &[0xDE, 0xAD, 0xBE, 0xEF]);
        assert_eq!(p.direction, None);
    }

    #[test]
    fn extended_id_has_eight_digits() {
        let p = parse("(1.000000) can1 12345678#01");
        assert!(p.frame.is_extended());
        assert_eq!(p.frame.id(), 0x1234_5678);
        let p = parse("(1.000000) can1 00000123#");
        assert!(p.frame.is_extended());
        assert_eq!(p.frame.id(), 0x123);
        assert!(p.frame.is_empty());
        assert!(matches!(
            kind("(1.0) can0 1234#00"),
            CandumpErrorKind::BadId(_)
        ));
        assert!(matches!(
            kind("(1.0) can0 800#00"),
            CandumpErrorKind::BadId(_)
        ));
        assert!(matches!(
            kind("(1.0) can0 80000001#00"),
            CandumpErrorKind::BadId(_)
        ));
    }

    #[test]
    fn fd_frame_with_flags_and_64_bytes() {
        let data = "00112233445566778899AABBCCDDEEFF".repeat(4);
        let line = format!("(1.500000) can0 123##1{data}");
        let p = parse(&line);
        assert!(p.frame.is_fd());
        assert!(p.frame.brs() && !p.frame.esi());
        assert_eq!(p.frame.len(), 64);
        assert_eq!(p.frame.data()[17], 0x11);
        assert_eq!(write_one(&p), format!("{line}\n"));
        let too_long = format!("(1.5) can0 123##1{data}00");
        assert!(matches!(
            kind(&too_long),
            CandumpErrorKind::TooManyDataBytes { max: 64, .. }
        ));
        assert!(matches!(
            kind("(1.5) can0 123##"),
            CandumpErrorKind::BadFdFlags
        ));
        assert!(matches!(
            kind("(1.5) can0 123##G00"),
            CandumpErrorKind::BadFdFlags
        ));
    }

    #[test]
    fn remote_frames_with_and_without_length() {
        let p = parse("(2.0) can0 123#R");
        assert!(p.frame.is_remote());
        assert_eq!(p.frame.len(), 0);
        let p = parse("(2.0) can0 123#R5");
        assert_eq!(p.frame.len(), 5);
        assert!(p.frame.data().is_empty());
        assert_eq!(write_one(&p), "(2.000000) can0 123#R5\n");
        assert!(matches!(
            kind("(2.0) can0 123#R9"),
            CandumpErrorKind::BadRemoteLength
        ));
        assert!(matches!(
            kind("(2.0) can0 123#R55"),
            CandumpErrorKind::BadRemoteLength
        ));
    }

    #[test]
    fn error_frame_by_flag_in_id() {
        let p = parse("(3.000000) can0 20000080#0000000000000000");
        assert!(p.frame.is_error());
        assert!(!p.frame.is_extended());
        assert_eq!(p.frame.id(), 0x80);
        assert_eq!(write_one(&p), "(3.000000) can0 20000080#0000000000000000\n");
    }

    #[test]
    fn direction_flag_after_frame() {
        let p = parse("(1.0) can0 123#11 R");
        assert_eq!(p.direction, Some(Direction::Rx));
        let p = parse("(1.0) can0 123#11 T");
        assert_eq!(p.direction, Some(Direction::Tx));
        assert_eq!(write_one(&p), "(1.000000) can0 123#11 T\n");
        assert!(matches!(
            kind("(1.0) can0 123#11 X"),
            CandumpErrorKind::TrailingText(_)
        ));
        assert!(matches!(
            kind("(1.0) can0 123#11 R R"),
            CandumpErrorKind::TrailingText(_)
        ));
    }

    #[test]
    fn raw_dlc_form() {
        let p = parse("(1.000000) can0 123#1122334455667788_C");
        assert_eq!(p.frame.raw_dlc(), 0xC);
        assert_eq!(write_one(&p), "(1.000000) can0 123#1122334455667788_C\n");
        assert!(matches!(
            kind("(1.0) can0 123#11_C"),
            CandumpErrorKind::BadRawDlc
        ));
        assert!(matches!(
            kind("(1.0) can0 123#1122334455667788_8"),
            CandumpErrorKind::BadRawDlc
        ));
    }

    #[test]
    fn data_errors_are_named() {
        assert!(matches!(
            kind("(1.0) can0 123#ABC"),
            CandumpErrorKind::OddHexDigits
        ));
        assert!(matches!(
            kind("(1.0) can0 123#ZZ"),
            CandumpErrorKind::BadHexDigit { found: 'Z' }
        ));
        assert!(matches!(
            kind("(1.0) can0 123#001122334455667788"),
            CandumpErrorKind::TooManyDataBytes { len: 9, max: 8, .. }
        ));
        assert!(matches!(
            kind("1.0 can0 123#00"),
            CandumpErrorKind::MissingTimestamp
        ));
        assert!(matches!(
            kind("(1.x) can0 123#00"),
            CandumpErrorKind::BadTimestamp(_)
        ));
        assert!(matches!(
            kind("(.5) can0 123#00"),
            CandumpErrorKind::BadTimestamp(_)
        ));
        assert!(matches!(kind("(1.5)"), CandumpErrorKind::MissingInterface));
        assert!(matches!(kind("(1.5) can0"), CandumpErrorKind::MissingFrame));
        assert!(matches!(kind("(1.5) can0 123"), CandumpErrorKind::BadId(_)));
        assert!(matches!(
            kind("(99999999999999999999.5) can0 123#"),
            CandumpErrorKind::BadTimestamp(_)
        ));
    }

    #[test]
    fn lenient_input_is_normalised() {
        let p = parse("  (1.5)   can0\t123#de.ad.be.ef  \r");
        assert_eq!(p.timestamp_us, 1_500_000);
        assert_eq!(p.frame.data(), &[0xDE, 0xAD, 0xBE, 0xEF]);
        assert_eq!(write_one(&p), "(1.500000) can0 123#DEADBEEF\n");
        let p = parse("(0000000001.123456789) can0 123#");
        assert_eq!(p.timestamp_us, 1_123_456);
    }

    #[test]
    fn reader_reports_bad_lines_and_goes_on() {
        let input = b"(1.0) can0 123#00\nbad\n\n(2.0) can1 456#R\n(3.0) can0 7FF#0011 R";
        let mut reader = CandumpReader::new(&input[..]);
        let a = reader.next().unwrap().unwrap();
        assert_eq!(a.frame.id(), 0x123);
        let e = reader.next().unwrap().unwrap_err();
        assert_eq!(e.line, 2);
        assert!(e
            .to_string()
            .starts_with("candump line 2: missing time stamp"));
        let b = reader.next().unwrap().unwrap();
        assert_eq!(reader.interface_name(b.interface), Some("can1"));
        let c = reader.next().unwrap().unwrap();
        assert_eq!(c.interface, a.interface);
        assert_eq!(c.direction, Some(Direction::Rx));
        assert!(reader.next().is_none());
        assert_eq!(reader.line_number(), 5);
    }

    #[test]
    fn overlong_lines_are_skipped_without_storing_them() {
        let mut input = Vec::new();
        input.extend_from_slice(b"(1.0) can0 123#00\n");
        input.extend_from_slice(&[b'A'; 100_000]);
        input.extend_from_slice(b"\n(2.0) can0 124#01\n");
        // A tiny BufReader capacity makes the long line arrive in many pieces.
        let buffered = io::BufReader::with_capacity(7, &input[..]);
        let mut reader = CandumpReader::with_max_line_len(buffered, 64);
        assert!(reader.next().unwrap().is_ok());
        let e = reader.next().unwrap().unwrap_err();
        assert!(matches!(e.kind, CandumpErrorKind::LineTooLong { max: 64 }));
        assert_eq!(e.line, 2);
        assert!(reader.lines.buf.capacity() < 1024);
        assert_eq!(reader.next().unwrap().unwrap().frame.id(), 0x124);
        assert!(reader.next().is_none());
    }

    #[test]
    fn io_errors_end_the_iteration() {
        struct Failing;
        impl io::Read for Failing {
            fn read(&mut self, _: &mut [u8]) -> io::Result<usize> {
                Err(io::Error::other("disk on fire"))
            }
        }
        let mut reader = CandumpReader::new(io::BufReader::new(Failing));
        let e = reader.next().unwrap().unwrap_err();
        assert!(matches!(e.kind, CandumpErrorKind::Io(_)));
        assert!(reader.next().is_none());
    }

    #[test]
    fn writer_rejects_bad_interface_names() {
        let f = CanFrame::new_classic(1, false, &[]).unwrap();
        let mut w = CandumpWriter::new(Vec::new());
        assert!(w.write_frame(0, "", &f, None).is_err());
        assert!(w.write_frame(0, "can 0", &f, None).is_err());
        w.write_frame(0, "can0", &f, None).unwrap();
        assert_eq!(w.into_inner(), b"(0.000000) can0 001#\n");
    }
}
