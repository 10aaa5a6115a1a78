//! Reading a candump log: lines of bounded length into one reused buffer, then records with
//! interned interface names; a bad line is one error naming its line, and reading goes on.

use std::io::{self, BufRead};

use crate::can::frame::{CanFrame, InterfaceId, LogRecord};

use super::fast::{self, LastSeconds, QuickName, QUICK_NAMES};
use super::parse::{parse_line_bytes, trim};
use super::{CandumpError, CandumpErrorKind, MAX_INTERFACES, MAX_LINE_LEN};

/// Reads lines from a `BufRead`, never holding more than `max_len` bytes of a line; longer
/// lines are consumed and reported as [`CandumpErrorKind::LineTooLong`]. A line that lies
/// whole in the reader's buffer (nearly every one) is handed out in place, without a copy; one
/// that straddles a refill is gathered into one reused buffer.
pub struct LineReader<R> {
    inner: R,
    /// The one line buffer, reused (the tests check it stays small).
    pub(super) buf: Vec<u8>,
    max_len: usize,
    line_no: u64,
    done: bool,
    /// Bytes of `inner`'s buffer handed out in place as the last line, consumed on the next call.
    pending: usize,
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
            pending: 0,
        }
    }

    /// Number of the line returned last (1-based; 0 before the first).
    pub fn line_number(&self) -> u64 {
        self.line_no
    }

    /// The next line without its `\n` (a `\r` before it is kept), with its number; `None` at
    /// the end of the input or after a read error.
    pub fn next_line(&mut self) -> Option<Result<(u64, &[u8]), CandumpError>> {
        match self.next_with(|_, _| None::<(usize, std::convert::Infallible)>)? {
            Next::Line(l) => Some(l),
            Next::Fast(never) => match never {},
        }
    }

    /// The next line as [`LineReader::next_line`] gives it, unless `fast` makes something of
    /// the bytes at the start of the reader's buffer first: given them and the length limit,
    /// it returns the bytes its line takes with the newline (at most the limit plus one) and
    /// what it read, and the line counts as read. `fast` sees the buffer once per call, before
    /// the newline is searched for, so a line it reads is scanned once.
    pub(super) fn next_with<T>(
        &mut self,
        fast: impl FnOnce(&[u8], usize) -> Option<(usize, T)>,
    ) -> Option<Next<'_, T>> {
        if self.done {
            return None;
        }
        self.inner.consume(std::mem::take(&mut self.pending));
        // A whole line in the reader's buffer: handed out in place. (A second `fill_buf`
        // returns the same bytes without reading, and keeps the borrow checker content.)
        let whole = match self.inner.fill_buf() {
            Ok(available) => {
                if let Some((used, t)) = fast(available, self.max_len) {
                    self.pending = used;
                    self.line_no += 1;
                    return Some(Next::Fast(t));
                }
                memchr::memchr(b'\n', available).filter(|&p| p <= self.max_len)
            }
            Err(_) => None,
        };
        if let Some(p) = whole {
            self.line_no += 1;
            return Some(Next::Line(match self.inner.fill_buf() {
                Ok(available) => {
                    self.pending = p + 1;
                    Ok((self.line_no, &available[..p]))
                }
                Err(e) => {
                    self.done = true;
                    Err(CandumpError {
                        line: self.line_no,
                        kind: CandumpErrorKind::Io(e),
                    })
                }
            }));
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
                    return Some(Next::Line(Err(CandumpError {
                        line: self.line_no,
                        kind: CandumpErrorKind::Io(e),
                    })));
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
        Some(Next::Line(if too_long {
            Err(CandumpError {
                line: self.line_no,
                kind: CandumpErrorKind::LineTooLong { max: self.max_len },
            })
        } else {
            Ok((self.line_no, &self.buf))
        }))
    }
}

/// What [`LineReader::next_with`] found: a record its fast reader made, or the line.
pub(super) enum Next<'a, T> {
    /// What the fast reader made of the line.
    Fast(T),
    /// The line (number and bytes), or why there is none.
    Line(Result<(u64, &'a [u8]), CandumpError>),
}

/// Iterator over the records of a candump log: one `Result` per non-blank line, so that a bad
/// line is reported and skipped rather than ending the read. Stops after an I/O error.
pub struct CandumpReader<R> {
    /// The bounded lines under the records (the tests look at its buffer).
    pub(super) lines: LineReader<R>,
    interfaces: Vec<String>,
    /// The first [`QUICK_NAMES`] short interface names in the fast reader's form.
    quick: Vec<QuickName>,
    /// The fast reader's seconds of the line before.
    last_seconds: LastSeconds,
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
            quick: Vec::new(),
            last_seconds: LastSeconds::default(),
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

    /// Reads the next record; `None` at the end of the input. A line of the common shape on
    /// an interface seen before is read in one pass from the buffer ([`fast::record`]);
    /// every other line by the general parser, which names what is wrong with it.
    pub fn read_record(&mut self) -> Option<Result<LogRecord, CandumpError>> {
        let mut rec = LogRecord {
            timestamp_us: 0,
            interface: InterfaceId(0),
            frame: CanFrame::empty(),
            direction: None,
        };
        Some(self.read_record_into(&mut rec)?.map(|()| rec))
    }

    /// [`CandumpReader::read_record`] into `out`, for a caller that reads many: the fast
    /// reader writes the frame in place instead of building a record and moving it through
    /// the results (a record is about 90 bytes). `out` holds the record after `Some(Ok(()))`;
    /// after an error or `None` its contents are unspecified.
    pub fn read_record_into(&mut self, out: &mut LogRecord) -> Option<Result<(), CandumpError>> {
        loop {
            let (quick, last) = (&self.quick, &mut self.last_seconds);
            let next = self.lines.next_with(|buf, max_len| {
                fast::record(buf, max_len, quick, last, out).map(|used| (used, ()))
            })?;
            let (line_no, line) = match next {
                Next::Fast(()) => return Some(Ok(())),
                Next::Line(Ok(l)) => l,
                Next::Line(Err(e)) => return Some(Err(e)),
            };
            if trim(line).is_empty() {
                continue;
            }
            let parsed = match parse_line_bytes(line) {
                Ok(p) => p,
                Err(kind) => {
                    return Some(Err(CandumpError {
                        line: line_no,
                        kind,
                    }))
                }
            };
            let interface = match intern(&mut self.interfaces, parsed.interface) {
                Some(id) => {
                    let known = self.quick.iter().any(|q| q.id() == id);
                    if !known && self.quick.len() < QUICK_NAMES {
                        self.quick.extend(QuickName::new(parsed.interface, id));
                    }
                    id
                }
                None => {
                    return Some(Err(CandumpError {
                        line: line_no,
                        kind: CandumpErrorKind::TooManyInterfaces {
                            max: MAX_INTERFACES,
                        },
                    }))
                }
            };
            *out = LogRecord {
                timestamp_us: parsed.timestamp_us,
                interface,
                frame: parsed.frame,
                direction: parsed.direction,
            };
            return Some(Ok(()));
        }
    }
}

/// The id of interface `name` (printable ASCII bytes, as the parser checked), adding it to
/// `names` the first time; `None` past [`MAX_INTERFACES`]. Names are compared byte by byte in
/// line: they are a few bytes long, shorter than a call to `memcmp`.
fn intern(names: &mut Vec<String>, name: &[u8]) -> Option<InterfaceId> {
    let same = |n: &String| n.len() == name.len() && n.bytes().zip(name).all(|(a, &b)| a == b);
    if let Some(i) = names.iter().position(same) {
        return Some(InterfaceId(i as u16));
    }
    if names.len() >= MAX_INTERFACES {
        return None;
    }
    names.push(String::from_utf8_lossy(name).into_owned());
    Some(InterfaceId((names.len() - 1) as u16))
}

impl<R: BufRead> Iterator for CandumpReader<R> {
    type Item = Result<LogRecord, CandumpError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.read_record()
    }
}
