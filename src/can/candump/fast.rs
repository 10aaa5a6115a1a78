//! The common candump line in one pass, straight from the reader's buffer: what candump writes
//! for a classic data frame on an interface seen before,
//!
//! ```text
//! (1700000000.123456) can0 123#1122334455667788\n
//! ```
//!
//! ten digits of seconds, a point, six of microseconds, one space, an interface name of at
//! most seven bytes, one space, a 3- or 8-digit identifier, `#`, 0 to 8 bytes of hex, and the
//! newline. The line is read once, left to right, and its newline found where the data end,
//! so no search for the newline runs before the parse, no interface name is looked up byte by
//! byte and nothing is copied. Anything else (another shape of time stamp, blanks that are not
//! one space, a carriage return, an interface not interned yet, CAN FD `##`, remote `R`,
//! error frames, a raw DLC `_`, a direction flag, too many data bytes, a line past the buffer
//! or past the length limit) is left to the general parser ([`super::parse`]), which reports
//! every error; for each line this accepts, the result is the general parser's (the tests
//! hold the two together on every shape and every single-byte change of it).

use crate::can::frame::{InterfaceId, LogRecord, CAN_SFF_MASK};
use crate::numeric::bytes::{decimal8, hex8, word_at};

use super::parse::HEX;

/// Longest interface name the fast path matches (its name and the space after it fit in one
/// eight-byte word); longer names go through the general parser.
const QUICK_NAME_MAX: usize = 7;
/// Interface names kept for the fast path's match: a logger has two or three buses; a log with
/// more names is still read right, the others through the general parser.
pub(super) const QUICK_NAMES: usize = 8;

/// An interned interface name as one word: its bytes followed by a space, and the mask of those
/// bytes, so that `word & mask == pattern` matches the name and its delimiter at once.
#[derive(Debug, Clone, Copy)]
pub(super) struct QuickName {
    pattern: u64,
    mask: u64,
    /// Bytes of the name.
    len: u8,
    id: InterfaceId,
}

impl QuickName {
    /// The quick form of `name` (interned as `id`), or `None` for a name too long for it.
    pub(super) fn new(name: &[u8], id: InterfaceId) -> Option<Self> {
        if name.is_empty() || name.len() > QUICK_NAME_MAX {
            return None;
        }
        let mut w = [0u8; 8];
        w[..name.len()].copy_from_slice(name);
        w[name.len()] = b' ';
        let bytes = name.len() + 1;
        let mask = if bytes == 8 {
            u64::MAX
        } else {
            (1u64 << (8 * bytes)) - 1
        };
        Some(QuickName {
            pattern: u64::from_le_bytes(w),
            mask,
            len: name.len() as u8,
            id,
        })
    }

    /// The interface id this name was interned as.
    pub(super) fn id(&self) -> InterfaceId {
        self.id
    }
}

/// The seconds of the line before, by the bytes that spell them: a log's seconds change once
/// a second, so most lines' seconds are the last line's, known by two word compares instead of
/// being read again (equal bytes, equal value).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct LastSeconds {
    /// The words at bytes 1 and 4 of the line (the ten digits and the point, bytes 1..12).
    key: [u64; 2],
    secs: u64,
}

/// `(` and ten digits, `.` and six digits, `)` and a space, at `b[0..20]`: the time stamp in
/// microseconds (at most 9,999,999,999,999,999, below `u64::MAX`, so no overflow to check).
#[inline]
fn stamp(b: &[u8], last: &mut LastSeconds) -> Option<u64> {
    if *b.first()? != b'(' {
        return None;
    }
    let key = [word_at(b, 1)?, word_at(b, 4)?];
    let secs = if key == last.key {
        last.secs
    } else {
        let secs_hi = decimal8(key[0])?;
        // Bytes 9..12: two digits of seconds and the point.
        let [.., d0, d1, point] = key[1].to_le_bytes();
        if point != b'.' || !d0.is_ascii_digit() || !d1.is_ascii_digit() {
            return None;
        }
        let secs = secs_hi * 100 + u64::from(d0 - b'0') * 10 + u64::from(d1 - b'0');
        *last = LastSeconds { key, secs };
        secs
    };
    // Bytes 12..20: six digits, `)`, a space; the digits read as eight with two leading zeros.
    let w = word_at(b, 12)?;
    if w >> 48 != u64::from(u16::from_le_bytes([b')', b' '])) {
        return None;
    }
    let micros = decimal8((w << 16) | u64::from_le_bytes(*b"00\0\0\0\0\0\0"))?;
    Some(secs * 1_000_000 + micros)
}

/// The line at the start of `buf` if it has the common shape, with an interface among `names`
/// and its newline within `max_len` bytes: its record written into `out`, and the bytes the
/// line takes with its newline. `out` is left as it was when the line is not taken.
#[inline]
pub(super) fn record(
    buf: &[u8],
    max_len: usize,
    names: &[QuickName],
    last: &mut LastSeconds,
    out: &mut LogRecord,
) -> Option<usize> {
    let timestamp_us = stamp(buf, last)?;
    let at = 20;
    let w = word_at(buf, at)?;
    let name = names.iter().find(|n| w & n.mask == n.pattern)?;
    let mut i = at + usize::from(name.len) + 1;
    // The identifier: three digits and `#`, or eight and `#` (no error flag, within 29 bits).
    let w = word_at(buf, i)?;
    let (id, extended) = if (w >> 24) as u8 == b'#' {
        let [a, b, c, ..] = w.to_le_bytes();
        let (a, b, c) = (
            HEX[usize::from(a)],
            HEX[usize::from(b)],
            HEX[usize::from(c)],
        );
        if (a | b | c) >= 16 {
            return None;
        }
        let id = u32::from(a) << 8 | u32::from(b) << 4 | u32::from(c);
        if id > CAN_SFF_MASK {
            return None;
        }
        i += 4;
        (id, false)
    } else if *buf.get(i + 8)? == b'#' {
        let id = hex8(w)?.swap_bytes();
        if id & 0xE000_0000 != 0 {
            return None;
        }
        i += 9;
        (id, true)
    } else {
        return None;
    };
    // Up to eight data bytes: four at a time while eight hex digits follow, then pair by pair.
    let mut data = [0u8; 8];
    let mut len = 0usize;
    while len < 8 {
        let Some(v) = word_at(buf, i).and_then(hex8) else {
            break;
        };
        data[len..len + 4].copy_from_slice(&v.to_le_bytes());
        len += 4;
        i += 8;
    }
    while len < 8 {
        let (Some(&a), Some(&b)) = (buf.get(i), buf.get(i + 1)) else {
            break;
        };
        let (hi, lo) = (HEX[usize::from(a)], HEX[usize::from(b)]);
        if (hi | lo) >= 16 {
            break;
        }
        data[len] = (hi << 4) | lo;
        len += 1;
        i += 2;
    }
    if *buf.get(i)? != b'\n' || i > max_len {
        return None;
    }
    out.frame.set_classic(id, extended, data, len as u8);
    out.timestamp_us = timestamp_us;
    out.interface = name.id;
    out.direction = None;
    Some(i + 1)
}
