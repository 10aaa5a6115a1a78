//! The common row of a wide numeric CSV read in one pass: every used cell a plain decimal, the
//! rest plain text, commas between, `\n` or `\r\n` at the end (nearly every row a logger or
//! fueltwin's own `simulate` writes).
//!
//! Why: the general path ([`crate::signals::rows::RowReader::next_row`], then a number parser
//! per cell) finds the line end, splits the line at its delimiters, trims each field and then
//! parses each cell, four passes over the same 20 to 100 bytes; that was about 1,100
//! instructions a row of three cells, a third of a whole replay. Here one pass over the line
//! parses each used cell as its digits go by and steps over the others, and a row that is
//! anything else (a quote, a blank, a letter, an exponent, a missing or extra field, a line
//! not yet whole in the buffer) is left unread for the general path, which reads it as it
//! always has, with every warning it gives. So the two paths give the same trace, bit for bit
//! (tested against the general path alone in `csv_input`).

use crate::signals::long_format::scan_plain_decimal;

/// The plan for a file's plain rows: which fields are read, and their values in the row read
/// last.
#[derive(Debug, Clone)]
pub(crate) struct PlainRows {
    /// For each field of the header, whether its cell is read as a number.
    used: Vec<bool>,
    /// The used cells' values in the row read last; NaN for an empty cell (a column without a
    /// sample in this row), unread fields 0.
    values: Vec<f64>,
    /// Longest line (bytes, without its line end) the general path accepts: a longer one is
    /// left to it, to stop reading as it does.
    max_line: usize,
}

impl PlainRows {
    /// The plan for rows of `fields` fields whose fields `used` are read as numbers; `None`
    /// where no row can be plain as this reader reads it: a delimiter other than the comma, a
    /// decimal comma, a clock time, or a missing-value marker that itself reads as a number (the
    /// general path must then compare every cell against it).
    pub fn plan(
        fields: usize,
        used: impl IntoIterator<Item = usize>,
        delimiter: u8,
        decimal_comma: bool,
        clock: bool,
        missing: &[String],
        max_line: usize,
    ) -> Option<Self> {
        if delimiter != b',' || decimal_comma || clock || fields == 0 {
            return None;
        }
        let mut plan = PlainRows {
            used: vec![false; fields],
            values: vec![0.0; fields],
            max_line,
        };
        for i in used {
            *plan.used.get_mut(i)? = true;
        }
        let numeric_marker = missing.iter().any(|m| {
            let mut probe = PlainRows {
                used: vec![true],
                values: vec![0.0],
                max_line,
            };
            let line = format!("{m}\n");
            !m.is_empty() && probe.parse(line.as_bytes()).is_some()
        });
        (!numeric_marker).then_some(plan)
    }

    /// The value of field `i` in the row read last (NaN where its cell was empty).
    #[inline]
    pub fn value(&self, i: usize) -> f64 {
        self.values[i]
    }

    /// Reads the line at the start of `pending` (the reader's unconsumed input, from the start
    /// of a line): `Some(bytes of the line and its line end)` where it is plain, its used cells'
    /// values then in [`PlainRows::value`]; `None` (nothing to consume) where the general path
    /// must read it.
    ///
    /// A used cell is `[+-]digits[.digits]` in at most 19 bytes after the sign with a value
    /// below 2^53, read as m / 10^k (the digits as the integer m, k after the point: both exact
    /// in an `f64`, so the one division rounds correctly and gives `str::parse`'s bits), or
    /// empty. Another cell is any ASCII without a quote or a carriage return.
    #[inline]
    pub fn parse(&mut self, pending: &[u8]) -> Option<usize> {
        let last = self.used.len() - 1;
        let mut i = 0;
        for f in 0..=last {
            if self.used[f] {
                match pending.get(i) {
                    // An empty cell: no sample of this column in this row.
                    Some(b',' | b'\n' | b'\r') => self.values[f] = f64::NAN,
                    _ => {
                        let (v, n) = scan_plain_decimal(pending.get(i..)?, false)?;
                        self.values[f] = v;
                        i += n;
                    }
                }
            } else {
                while let Some(&b) = pending.get(i) {
                    if b == b',' || b == b'\n' {
                        break;
                    }
                    if b == b'\r' && f == last && pending.get(i + 1) == Some(&b'\n') {
                        break;
                    }
                    if b >= 0x80 || b == b'"' || b == b'\r' {
                        return None;
                    }
                    i += 1;
                }
            }
            // The cell's end: a comma before the next field, the line end after the last.
            let b = *pending.get(i)?;
            if f < last {
                if b != b',' {
                    return None;
                }
                i += 1;
            } else if matches!(b, b'\n' | b'\r' | b',') {
                return self.line_end(pending, i);
            } else {
                return None;
            }
        }
        None
    }

    /// The end of a line whose last header field ends at `i`: `\n`, `\r\n`, or further fields
    /// (more than the header names, not read) up to one of those.
    #[inline]
    fn line_end(&self, pending: &[u8], mut i: usize) -> Option<usize> {
        let text = loop {
            let b = *pending.get(i)?;
            match b {
                b'\n' => break i,
                b'\r' if pending.get(i + 1) == Some(&b'\n') => {
                    i += 1;
                    break i - 1;
                }
                b',' => {}
                _ if b >= 0x80 || b == b'"' || b == b'\r' => return None,
                _ => {}
            }
            i += 1;
        };
        // A blank line (a header of one field read as empty) is the general path's to skip.
        (text > 0 && text <= self.max_line).then_some(i + 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(fields: usize, used: &[usize]) -> PlainRows {
        PlainRows::plan(
            fields,
            used.iter().copied(),
            b',',
            false,
            false,
            &[],
            1 << 20,
        )
        .unwrap()
    }

    #[test]
    fn reads_plain_rows_and_leaves_the_rest() {
        let mut p = plan(3, &[0, 1]);
        assert_eq!(p.parse(b"0.1,12.5,x\nrest"), Some(11));
        assert_eq!((p.value(0), p.value(1)), (0.1, 12.5));
        assert_eq!(p.parse(b"-3,,abc\r\n"), Some(9));
        assert_eq!(p.value(0), -3.0);
        assert!(p.value(1).is_nan());
        assert_eq!(
            p.parse(b"1,2,3,4,5\n"),
            Some(10),
            "extra fields are not read"
        );
        for line in [
            &b"1,2,3"[..],                 // no line end yet
            b"1,2\n",                      // a field short
            b"1, 2,3\n",                   // a blank
            b"1,2e3,3\n",                  // an exponent
            b"1,\"2\",3\n",                // a quote
            b"1,2,a\rb\n",                 // a lone carriage return
            b"1,2,\xc3\xa9\n",             // not ASCII
            b"1,-,3\n",                    // a sign alone
            b"1,.,3\n",                    // a point alone
            b"1,1.2.3,3\n",                // two points
            b"1,12345678901234567890,3\n", // 20 digits
            b"1,9007199254740992,3\n",     // 2^53
            b"\n",
        ] {
            assert_eq!(p.parse(line), None, "{}", String::from_utf8_lossy(line));
        }
        assert_eq!(p.parse(b"1,9007199254740991,3\n"), Some(21));
        assert_eq!(p.value(1), 9_007_199_254_740_991.0);
    }

    #[test]
    fn a_numeric_missing_marker_or_another_layout_has_no_plan() {
        let none = |d, dc, clock, missing: &[&str]| {
            let m: Vec<String> = missing.iter().map(|s| s.to_string()).collect();
            PlainRows::plan(2, [0, 1], d, dc, clock, &m, 100).is_none()
        };
        assert!(none(b';', false, false, &[]));
        assert!(none(b',', true, false, &[]));
        assert!(none(b',', false, true, &[]));
        assert!(none(b',', false, false, &["NA", "-999"]));
        assert!(!none(b',', false, false, &["NA", "-", ""]));
    }

    #[test]
    fn values_are_the_standard_parsers_bits() {
        let mut p = plan(1, &[0]);
        let mut rng = crate::numeric::rng::Rng::new(7);
        for _ in 0..20_000 {
            // Up to 15 digits: below 2^53 (more may not be, and go to the general parser).
            let digits = 1 + (rng.next_u64() % 15) as usize;
            let point = (rng.next_u64() % (digits as u64 + 2)) as usize;
            let mut s = String::new();
            if rng.next_u64().is_multiple_of(3) {
                s.push('-');
            }
            for j in 0..digits {
                if j == point {
                    s.push('.');
                }
                s.push(char::from(b'0' + (rng.next_u64() % 10) as u8));
            }
            // What follows the line varies, so that the eight-byte steps meet the buffer's end.
            let pad = (rng.next_u64() % 12) as usize;
            let line = format!("{s}\n{}", "7".repeat(pad));
            let got = p.parse(line.as_bytes()).map(|_| p.value(0));
            let want: f64 = s.parse().unwrap();
            assert_eq!(got.map(f64::to_bits), Some(want.to_bits()), "{s}");
        }
    }
}
