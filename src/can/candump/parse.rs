//! One candump line into its parts (time stamp, interface, frame, direction) without
//! allocating; every way a line can be wrong is a [`CandumpErrorKind`] naming it.

use crate::can::frame::{
    CanFrame, Direction, CANFD_MAX_LEN, CAN_EFF_MASK, CAN_ERR_FLAG, CAN_MAX_LEN, CAN_SFF_MASK,
};

use super::{CandumpErrorKind, MAX_INTERFACE_LEN};
use crate::numeric::bytes::{decimal8, hex8, is_digit_at, splat, word_at, zero_bytes};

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
/// This is the allocation-free core of [`CandumpReader`](super::CandumpReader); it is public for callers that keep
/// the raw line too (e.g. `decode`, which prints it).
pub fn parse_line(line: &[u8]) -> Result<ParsedLine<'_>, CandumpErrorKind> {
    let p = parse_line_bytes(line)?;
    // All bytes are printable ASCII (checked), so this cannot fail.
    let interface = std::str::from_utf8(p.interface)
        .map_err(|_| CandumpErrorKind::BadInterface("not UTF-8"))?;
    Ok(ParsedLine {
        timestamp_us: p.timestamp_us,
        interface,
        frame: p.frame,
        direction: p.direction,
    })
}

/// A [`ParsedLine`] with the interface name as its bytes (printable ASCII, checked): what the
/// reader interns by bytes, so that a line costs no UTF-8 check.
#[derive(Debug, Clone, Copy)]
pub(super) struct ParsedBytes<'a> {
    pub timestamp_us: u64,
    pub interface: &'a [u8],
    pub frame: CanFrame,
    pub direction: Option<Direction>,
}

/// [`parse_line`] with the interface left as bytes.
pub(super) fn parse_line_bytes(line: &[u8]) -> Result<ParsedBytes<'_>, CandumpErrorKind> {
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
    Ok(ParsedBytes {
        timestamp_us,
        interface: iface_bytes,
        frame,
        direction,
    })
}

pub(super) fn trim(mut s: &[u8]) -> &[u8] {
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
    ///
    /// Eight bytes at a time while eight are left (a frame's text is 20 bytes or so), then
    /// byte by byte.
    fn token(&mut self) -> &'a [u8] {
        let rest = self.s.get(self.i..).unwrap_or(&[]);
        let mut n = 0;
        while let Some(w) = word_at(rest, n) {
            let m = zero_bytes(w ^ splat(b' ')) | zero_bytes(w ^ splat(b'\t'));
            if m != 0 {
                n += (m.trailing_zeros() / 8) as usize;
                self.i += n;
                return &rest[..n];
            }
            n += 8;
        }
        n += rest[n..]
            .iter()
            .position(|&b| b == b' ' || b == b'\t')
            .unwrap_or(rest.len() - n);
        self.i += n;
        &rest[..n]
    }

    fn rest(&self) -> &'a [u8] {
        &self.s[self.i.min(self.s.len())..]
    }
}

fn parse_timestamp(cur: &mut Cursor<'_>) -> Result<u64, CandumpErrorKind> {
    let mut secs: u64 = 0;
    let mut int_digits = 0usize;
    // Eight digits at a time while eight follow (a time stamp has ten before the point): the
    // same value, and the same overflow, as digit by digit (the value only grows).
    while let Some(v) = word_at(cur.s, cur.i).and_then(decimal8) {
        secs = secs
            .checked_mul(100_000_000)
            .and_then(|s| s.checked_add(v))
            .ok_or(CandumpErrorKind::BadTimestamp("seconds out of range"))?;
        int_digits += 8;
        cur.i += 8;
    }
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
        // The usual six digits (microseconds) and no seventh, in one word: as two leading
        // zeros and the six, read as eight.
        if let Some(w) = word_at(cur.s, cur.i) {
            if !is_digit_at(w, 6) {
                if let Some(v) = decimal8((w << 16) | u64::from_le_bytes(*b"00\0\0\0\0\0\0")) {
                    micros = v;
                    frac_digits = 6;
                    cur.i += 6;
                }
            }
        }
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

/// Each byte's value as a hex digit, or 0xFF: one load per digit instead of three ranges
/// (the digits of a frame's data are most of a candump line).
pub(super) const HEX: [u8; 256] = {
    let mut t = [0xFFu8; 256];
    let mut i = 0;
    while i < 10 {
        t[b'0' as usize + i] = i as u8;
        i += 1;
    }
    let mut i = 0;
    while i < 6 {
        t[b'A' as usize + i] = 10 + i as u8;
        t[b'a' as usize + i] = 10 + i as u8;
        i += 1;
    }
    t
};

#[inline]
fn hex_val(b: u8) -> Option<u8> {
    let v = HEX[usize::from(b)];
    (v < 16).then_some(v)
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
    // The common case first: pairs of hex digits without separators, as candump writes them;
    // eight digits (four bytes) at a time while eight hex digits follow and four bytes fit,
    // then pair by pair (the same bytes as pair by pair throughout).
    while len + 4 <= max {
        let Some(v) = word_at(data, i).and_then(hex8) else {
            break;
        };
        buf[len..len + 4].copy_from_slice(&v.to_le_bytes());
        len += 4;
        i += 8;
    }
    while let [a, b, ..] = data[i..] {
        let (hi, lo) = (HEX[usize::from(a)], HEX[usize::from(b)]);
        if (hi | lo) >= 16 || len == max {
            break;
        }
        buf[len] = (hi << 4) | lo;
        len += 1;
        i += 2;
    }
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
