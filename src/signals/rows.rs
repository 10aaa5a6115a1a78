//! The row reader both CSV readers share (the wide reader [`crate::signals::csv_input`] and the
//! long-format reader [`crate::signals::long_format`]): a row read, a bad row named by its line
//! and skipped, or the end, with an I/O error or an over-long line ending the file but keeping
//! what was read before it.
//!
//! Why its own reader and not `csv::Reader`: with `Trim::All` that reader builds two new
//! records for every row (its `trim` allocates), which with the byte-at-a-time parser and a
//! second copy through a line-limiting wrapper cost about two thirds of a whole replay. Here
//! the input is read in large blocks into one buffer that is reused; a line without a quote
//! or a lone carriage return (nearly every line of a logger's CSV) is split in place at its
//! delimiters and trimmed by moving the field bounds, so a row costs no allocation and no
//! copy. A line with a quote goes to `csv_core`, the parser under the `csv` crate, with the
//! same settings (`"` quotes, doubled quotes inside, `\r`, `\n` or `\r\n` ending a record, a
//! UTF-8 byte order mark dropped at the start), so quoted fields, delimiters and line breaks
//! inside quotes read exactly as before. Fields are trimmed as `csv`'s `Trim::All` trims them
//! (`str::trim`), rows that are not UTF-8 are skipped with a warning naming the line, blank
//! lines are skipped, and a line longer than the limit stops reading with the rows before it
//! kept (tested against `csv::Reader` in this file). A row's line in messages is the line it
//! starts on; `csv` gave the line where its search for the row began, one too early in a file
//! with `\r\n` line ends or after a blank line.

use std::io::Read;

use csv_core::ReadRecordResult;

use crate::numeric::bytes::{splat, zero_bytes};
use crate::signals::trace::Trace;

/// What [`RowReader::next_row`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Row {
    /// A row is in the reader ([`RowReader::record`]); [`RowReader::line`] is its line.
    Read,
    /// An unreadable row, warned about by its line and skipped.
    Skipped,
    /// The end of the file, or reading stopped (warned about).
    End,
}

/// Why reading stopped early: an I/O error or an over-long line, as its message.
#[derive(Debug)]
struct Stop(String);

/// Longest accepted line (bytes): a file without line breaks must not be read into one record.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// Bytes asked of the input at a time.
const BLOCK: usize = 1 << 16;

/// Rows of delimited text, read without an allocation or a copy per row (see the module
/// documentation).
pub struct RowReader<R> {
    inner: R,
    /// Input read and not yet consumed: `buf[pos..len]`.
    buf: Vec<u8>,
    pos: usize,
    len: usize,
    /// How far from `pos` the current line has been searched for its `\n` already.
    searched: usize,
    eof: bool,
    /// Whether the start of the input (where a byte order mark may be) is still ahead.
    at_start: bool,
    /// The 1-based number of the physical line at `pos`.
    line_at_pos: usize,
    /// The line of the row read last (the header's, then each data row's).
    line: usize,
    delimiter: u8,
    max_line: usize,
    /// The current row's text is `buf[text]` (a line split in place) or `core_out[..text.end]`.
    in_core: bool,
    text: std::ops::Range<usize>,
    /// Field bounds in the row's text, trimmed.
    bounds: Vec<(usize, usize)>,
    /// The quoted-line parser, its field bytes and ends, and the end of the physical line it is
    /// being fed (`None` between lines).
    core: csv_core::Reader,
    core_out: Vec<u8>,
    core_ends: Vec<usize>,
    core_feed_end: Option<usize>,
    /// After a stop, every further call is the end.
    stopped: bool,
}

/// One row of a [`RowReader`]: its trimmed fields.
#[derive(Debug, Clone, Copy)]
pub struct Record<'a> {
    /// The row's text, checked as UTF-8 when it was read (a row that is not was skipped).
    text: &'a [u8],
    bounds: &'a [(usize, usize)],
}

impl<'a> Record<'a> {
    /// Field `i`, trimmed; `None` past the last.
    pub fn get(&self, i: usize) -> Option<&'a str> {
        std::str::from_utf8(self.get_bytes(i)?).ok()
    }

    /// Field `i`'s bytes, trimmed; `None` past the last. For the number parser, which reads
    /// bytes: a cell costs no UTF-8 check (the row had its check when it was read).
    #[inline]
    pub fn get_bytes(&self, i: usize) -> Option<&'a [u8]> {
        let &(a, b) = self.bounds.get(i)?;
        self.text.get(a..b)
    }

    /// The number of fields.
    pub fn len(&self) -> usize {
        self.bounds.len()
    }

    /// The fields in order, trimmed.
    pub fn iter(&self) -> impl Iterator<Item = &'a str> + 'a {
        let r = *self;
        (0..r.len()).map(move |i| r.get(i).unwrap_or(""))
    }
}

impl<R: Read> RowReader<R> {
    /// A reader of `delimiter`-separated rows from `inner`; a line longer than `max_line`
    /// bytes (without its `\n`) stops reading.
    pub fn new(inner: R, delimiter: u8, max_line: usize) -> Self {
        let mut core = csv_core::ReaderBuilder::new().delimiter(delimiter).build();
        // csv_core drops a byte order mark at the start of the first input it is given; a
        // blank line first makes that input this one, not a later quoted line (the reader
        // drops the mark at the start of the file itself).
        let _ = core.read_record(b"\n", &mut [0u8; 1], &mut [0usize; 1]);
        RowReader {
            inner,
            buf: vec![0; 2 * BLOCK],
            pos: 0,
            len: 0,
            searched: 0,
            eof: false,
            at_start: true,
            line_at_pos: 1,
            line: 1,
            delimiter,
            max_line,
            in_core: false,
            text: 0..0,
            bounds: Vec::new(),
            core,
            core_out: vec![0; 256],
            core_ends: vec![0; 16],
            core_feed_end: None,
            stopped: false,
        }
    }

    /// The line of the row read last (1-based; the header's before the first data row).
    pub fn line(&self) -> usize {
        self.line
    }

    /// The row read last (no fields after a row that was skipped).
    pub fn record(&self) -> Record<'_> {
        let text = if self.in_core {
            &self.core_out[self.text.clone()]
        } else {
            &self.buf[self.text.clone()]
        };
        Record {
            text,
            bounds: &self.bounds,
        }
    }

    /// Reads the header (the first row): its fields, trimmed; empty for an empty input. An
    /// I/O error, an over-long line or text that is not UTF-8 is the error's message.
    pub fn header(&mut self) -> Result<Vec<String>, String> {
        match self.read() {
            Ok(Some(Ok(()))) => Ok(self.record().iter().map(str::to_string).collect()),
            Ok(Some(Err(e))) => Err(e),
            Ok(None) => Ok(Vec::new()),
            Err(Stop(e)) => Err(e),
        }
    }

    /// Reads the next row, warning about a bad row (by its line) or an early stop through
    /// `trace`, prefixed by `origin`.
    pub fn next_row(&mut self, trace: &mut Trace, origin: &str) -> Row {
        if self.plain_row() {
            return Row::Read;
        }
        let last = self.line;
        match self.read() {
            Ok(Some(Ok(()))) => Row::Read,
            Ok(Some(Err(e))) => {
                let line = self.line;
                trace.warn(format!(
                    "{origin}: line {line}: unreadable row skipped: {e}"
                ));
                Row::Skipped
            }
            Ok(None) => Row::End,
            Err(Stop(e)) => {
                // A read error or an over-long line: keep what was read so far.
                trace.warn(format!(
                    "{origin}: after line {last}: reading stopped: {e}; the rows before are kept"
                ));
                Row::End
            }
        }
    }

    /// The unconsumed input from the start of the next line, for a caller that reads the
    /// common row itself ([`crate::signals::plain_rows`]) and hands back what it read with
    /// [`RowReader::consume_plain`]; `None` where the next row is the general path's (the start
    /// of the input, where a byte order mark may be; a quoted field running on; after a stop).
    #[inline]
    pub fn pending(&self) -> Option<&[u8]> {
        self.at_plain_line().then(|| &self.buf[self.pos..self.len])
    }

    /// Whether the next line may be read as the common row (by [`RowReader::plain_row`] or a
    /// caller of [`RowReader::pending`]): not the start of the input, no quoted field running
    /// on, no stop.
    #[inline]
    fn at_plain_line(&self) -> bool {
        !(self.stopped || self.at_start || self.core_feed_end.is_some())
    }

    /// Consumes the first `n` bytes of [`RowReader::pending`], one whole line with its `\n`,
    /// read by the caller as a row: the line count moves on as [`RowReader::next_row`] moves it
    /// (the row's line is then [`RowReader::line`]); the reader holds no fields of it.
    #[inline]
    pub fn consume_plain(&mut self, n: usize) {
        self.line = self.line_at_pos;
        self.in_core = false;
        self.text = 0..0;
        self.bounds.clear();
        self.consume_line(self.pos + n - 1, true);
    }

    /// The common row in one pass, without the layers of [`RowReader::read`]: a whole line
    /// already in the buffer, not blank, not over-long, ASCII and without a quote or a lone
    /// carriage return (nearly every line of a logger's CSV). `false` where the line is
    /// anything else, with nothing consumed: the general path then reads the same line (and
    /// splits it again). The row is what the general path makes of it: the same split and
    /// trim, the same line count.
    #[inline]
    fn plain_row(&mut self) -> bool {
        if !self.at_plain_line() {
            return false;
        }
        let from = self.pos + self.searched;
        let Some(p) = memchr::memchr(b'\n', &self.buf[from..self.len]) else {
            return false;
        };
        let (start, end) = (self.pos, from + p);
        if end - start > self.max_line {
            return false;
        }
        let mut stop = end;
        if stop > start && self.buf[stop - 1] == b'\r' {
            stop -= 1;
        }
        if stop == start || self.split_line(start, stop) != Some(true) {
            return false;
        }
        self.line = self.line_at_pos;
        self.in_core = false;
        self.text = start..stop;
        self.consume_line(end, true);
        // An ASCII row is valid UTF-8: trimming is all there is to do, and it cannot fail.
        let trimmed = self.check_and_trim(true);
        debug_assert!(trimmed.is_ok());
        true
    }

    /// The next row into `text`/`bounds`: `Some(Ok)` a row, `Some(Err)` a row that is not
    /// UTF-8 (its message), `None` the end.
    fn read(&mut self) -> Result<Option<Result<(), String>>, Stop> {
        if self.stopped {
            return Ok(None);
        }
        let r = self.read_row();
        if r.is_err() {
            self.stopped = true;
        }
        r
    }

    fn read_row(&mut self) -> Result<Option<Result<(), String>>, Stop> {
        loop {
            if self.core_feed_end.is_some() {
                // The rest of a line the quoted-line parser has begun.
                if let Some(r) = self.core_row()? {
                    return Ok(Some(r));
                }
                continue;
            }
            let Some((end, newline)) = self.fill_line()? else {
                return Ok(None);
            };
            let start = self.pos;
            let mut stop = end;
            if stop > start && self.buf[stop - 1] == b'\r' {
                stop -= 1;
            }
            if stop == start {
                // A blank line: no row.
                self.consume_line(end, newline);
                continue;
            }
            let Some(ascii) = self.split_line(start, stop) else {
                self.core_feed_end = Some(end + usize::from(newline));
                if let Some(r) = self.core_row()? {
                    return Ok(Some(r));
                }
                continue;
            };
            self.line = self.line_at_pos;
            self.in_core = false;
            self.text = start..stop;
            self.consume_line(end, newline);
            return Ok(Some(self.check_and_trim(ascii)));
        }
    }

    /// Splits `buf[start..stop]` at the delimiter into `bounds` (relative to `start`):
    /// `Some(whether the line is ASCII)`, or `None` where the line needs the quoted-line
    /// parser (a quote, or a carriage return inside).
    ///
    /// Eight bytes at a time: [`zero_bytes`] marks the bytes of a word equal to the delimiter,
    /// a quote or a carriage return, and each marked delimiter is a field's end; the last few
    /// bytes go one at a time. About a quarter of the instructions of a loop over bytes.
    #[inline]
    fn split_line(&mut self, start: usize, stop: usize) -> Option<bool> {
        let d = self.delimiter;
        if d == b'\r' || d == b'\n' {
            return None;
        }
        self.bounds.clear();
        let line = &self.buf[start..stop];
        let (delims, quotes, crs) = (splat(d), splat(b'"'), splat(b'\r'));
        let mut field = 0;
        let mut high = 0u64;
        let mut chunks = line.chunks_exact(8);
        let mut base = 0;
        for c in &mut chunks {
            let mut word = [0u8; 8];
            word.copy_from_slice(c);
            let w = u64::from_le_bytes(word);
            high |= w;
            if zero_bytes(w ^ quotes) | zero_bytes(w ^ crs) != 0 {
                return None;
            }
            let mut m = zero_bytes(w ^ delims);
            while m != 0 {
                let i = base + (m.trailing_zeros() / 8) as usize;
                self.bounds.push((field, i));
                field = i + 1;
                m &= m - 1;
            }
            base += 8;
        }
        let mut tail_high = 0u8;
        for (j, &b) in chunks.remainder().iter().enumerate() {
            tail_high |= b;
            if b == d {
                self.bounds.push((field, base + j));
                field = base + j + 1;
            } else if b == b'"' || b == b'\r' {
                return None;
            }
        }
        self.bounds.push((field, line.len()));
        Some(high & splat(0x80) == 0 && tail_high < 0x80)
    }

    /// Checks the current row's text as UTF-8 (unless it is known to be ASCII) and trims its
    /// fields as `str::trim` does.
    #[inline]
    fn check_and_trim(&mut self, ascii: bool) -> Result<(), String> {
        let bytes = if self.in_core {
            &self.core_out[self.text.clone()]
        } else {
            &self.buf[self.text.clone()]
        };
        if !ascii {
            if let Err(e) = std::str::from_utf8(bytes) {
                let at = e.valid_up_to();
                let field = self.bounds.iter().position(|&(_, b)| at <= b).unwrap_or(0);
                let near = at - self.bounds.get(field).map_or(0, |f| f.0);
                // A skipped row has no fields.
                self.bounds.clear();
                return Err(format!(
                    "invalid utf-8: invalid UTF-8 in field {field} near byte index {near}"
                ));
            }
        }
        // `char::is_whitespace` among ASCII bytes.
        let blank = |b: u8| matches!(b, b' ' | b'\t'..=b'\r');
        for f in &mut self.bounds {
            let (mut a, mut b) = *f;
            // Nearly every field: no blank at either end (every ASCII blank is at most b' ').
            if ascii && a < b && bytes[a] > b' ' && bytes[b - 1] > b' ' {
                continue;
            }
            while a < b && blank(bytes[a]) {
                a += 1;
            }
            while b > a && blank(bytes[b - 1]) {
                b -= 1;
            }
            if !ascii && a < b && (bytes[a] >= 0x80 || bytes[b - 1] >= 0x80) {
                // Unicode blanks (a no-break space, say) at an end: `a` and `b` moved over
                // ASCII only, so they lie on character boundaries of the checked text.
                let field = std::str::from_utf8(&bytes[a..b]).unwrap_or("");
                let trimmed = field.trim_start();
                a += field.len() - trimmed.len();
                b = a + trimmed.trim_end().len();
            }
            *f = (a, b);
        }
        Ok(())
    }

    /// Consumes the line ending at `end` (and its `\n`).
    fn consume_line(&mut self, end: usize, newline: bool) {
        self.pos = end + usize::from(newline);
        self.searched = 0;
        if newline {
            self.line_at_pos += 1;
        }
    }

    /// Feeds the quoted-line parser the rest of the current physical line, and the lines after
    /// it while a quoted field runs on; `Some` once it has a row, `None` where the line ended
    /// without one (a blank remainder).
    fn core_row(&mut self) -> Result<Option<Result<(), String>>, Stop> {
        let (mut nout, mut nend) = (0usize, 0usize);
        let mut first_line = self.line_at_pos;
        // Whether a row has begun: any byte but a line end consumed (an opening quote alone
        // gives no output yet).
        let mut started = false;
        loop {
            let input: &[u8] = match self.core_feed_end {
                Some(e) => &self.buf[self.pos..e],
                None => match self.fill_line()? {
                    Some((end, newline)) => {
                        let e = end + usize::from(newline);
                        self.core_feed_end = Some(e);
                        &self.buf[self.pos..e]
                    }
                    None => &[],
                },
            };
            let at_end = input.is_empty();
            if !started {
                first_line = self.line_at_pos;
            }
            let (res, nin, o, n) = self.core.read_record(
                input,
                &mut self.core_out[nout..],
                &mut self.core_ends[nend..],
            );
            let ended_line = input[..nin].last() == Some(&b'\n');
            started |= input[..nin].iter().any(|&b| b != b'\r' && b != b'\n');
            self.pos += nin;
            nout += o;
            nend += n;
            if let Some(e) = self.core_feed_end {
                if self.pos >= e {
                    self.core_feed_end = None;
                    self.searched = 0;
                    if ended_line {
                        self.line_at_pos += 1;
                    }
                }
            }
            match res {
                ReadRecordResult::InputEmpty => {
                    if !started && !at_end {
                        return Ok(None);
                    }
                }
                ReadRecordResult::OutputFull => {
                    let n = self.core_out.len() * 2;
                    self.core_out.resize(n, 0);
                }
                ReadRecordResult::OutputEndsFull => {
                    let n = self.core_ends.len() * 2;
                    self.core_ends.resize(n, 0);
                }
                ReadRecordResult::Record => {
                    self.bounds.clear();
                    let mut a = 0;
                    for &b in &self.core_ends[..nend] {
                        self.bounds.push((a, b));
                        a = b;
                    }
                    self.line = first_line;
                    self.in_core = true;
                    self.text = 0..nout;
                    return Ok(Some(self.check_and_trim(false)));
                }
                // Only with no input left: the end of the file.
                ReadRecordResult::End => return Ok(None),
            }
            if at_end && matches!(res, ReadRecordResult::InputEmpty) {
                return Ok(None);
            }
        }
    }

    /// Makes `buf[pos..]` hold one whole line; its end (before the `\n`) and whether a `\n`
    /// follows, or `None` at the end of the input.
    fn fill_line(&mut self) -> Result<Option<(usize, bool)>, Stop> {
        loop {
            if self.at_start && (self.len - self.pos >= 3 || self.eof) {
                self.at_start = false;
                if self.buf[self.pos..self.len].starts_with(b"\xef\xbb\xbf") {
                    self.pos += 3;
                }
            }
            if !self.at_start {
                let from = self.pos + self.searched;
                if let Some(p) = memchr::memchr(b'\n', &self.buf[from..self.len]) {
                    let end = from + p;
                    self.check_length(end - self.pos)?;
                    return Ok(Some((end, true)));
                }
                self.searched = self.len - self.pos;
                self.check_length(self.searched)?;
                if self.eof {
                    return Ok((self.len > self.pos).then_some((self.len, false)));
                }
            }
            self.refill()?;
        }
    }

    fn check_length(&self, n: usize) -> Result<(), Stop> {
        if n > self.max_line {
            return Err(Stop(format!(
                "line {} is longer than {} bytes",
                self.line_at_pos, self.max_line
            )));
        }
        Ok(())
    }

    /// Reads more input behind what is unconsumed (moved to the front of the buffer first).
    fn refill(&mut self) -> Result<(), Stop> {
        if self.pos > 0 {
            self.buf.copy_within(self.pos..self.len, 0);
            self.len -= self.pos;
            self.pos = 0;
        }
        if self.buf.len() - self.len < BLOCK {
            let n = self.buf.len() + BLOCK;
            self.buf.resize(n, 0);
        }
        loop {
            match self.inner.read(&mut self.buf[self.len..]) {
                Ok(0) => {
                    self.eof = true;
                    return Ok(());
                }
                Ok(n) => {
                    self.len += n;
                    return Ok(());
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(Stop(e.to_string())),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A reader that hands out at most `step` bytes a call, so that lines and quoted fields
    /// straddle the reader's refills.
    struct Trickle<'a> {
        data: &'a [u8],
        step: usize,
    }

    impl Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = self.step.min(buf.len()).min(self.data.len());
            buf[..n].copy_from_slice(&self.data[..n]);
            self.data = &self.data[n..];
            Ok(n)
        }
    }

    /// What a reader gave: each row's line and fields, or a skipped row's line.
    type Rows = Vec<(usize, Option<Vec<String>>)>;

    /// The rows as `csv::Reader` (flexible, `Trim::All`, no header row) reads them: the
    /// behaviour this reader keeps.
    fn with_csv(data: &[u8], delimiter: u8) -> Rows {
        let mut rdr = csv::ReaderBuilder::new()
            .flexible(true)
            .trim(csv::Trim::All)
            .has_headers(false)
            .delimiter(delimiter)
            .from_reader(data);
        let mut rec = csv::StringRecord::new();
        let mut out = Vec::new();
        loop {
            match rdr.read_record(&mut rec) {
                Ok(false) => break,
                Ok(true) => out.push((
                    rec.position().unwrap().line() as usize,
                    Some(rec.iter().map(str::to_string).collect()),
                )),
                Err(e) => out.push((e.position().unwrap().line() as usize, None)),
            }
        }
        out
    }

    fn with_rows(data: &[u8], delimiter: u8, step: usize) -> (Rows, Trace) {
        let mut rdr = RowReader::new(Trickle { data, step }, delimiter, MAX_LINE_BYTES);
        let mut trace = Trace::new("t");
        let mut out = Vec::new();
        loop {
            match rdr.next_row(&mut trace, "t") {
                Row::Read => out.push((
                    rdr.line(),
                    Some(rdr.record().iter().map(str::to_string).collect()),
                )),
                Row::Skipped => out.push((rdr.line(), None)),
                Row::End => break,
            }
        }
        (out, trace)
    }

    fn csvish() -> impl Strategy<Value = Vec<u8>> {
        let piece = prop_oneof![
            4 => Just(b"1.5".to_vec()),
            2 => Just(b"ab".to_vec()),
            6 => Just(b",".to_vec()),
            2 => Just(b";".to_vec()),
            3 => Just(b"\"".to_vec()),
            3 => Just(b"\n".to_vec()),
            2 => Just(b"\r".to_vec()),
            2 => Just(b"\r\n".to_vec()),
            2 => Just(b" ".to_vec()),
            1 => Just(b"\t".to_vec()),
            1 => Just("é\u{a0}".as_bytes().to_vec()),
            1 => Just(vec![0xff]),
            1 => Just(b"\xef\xbb\xbf".to_vec()),
        ];
        prop::collection::vec(piece, 0..60).prop_map(|p| p.concat())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 2000, .. ProptestConfig::default() })]

        #[test]
        fn reads_as_the_csv_crate_does(data in csvish(), step in 1usize..9, semi in any::<bool>()) {
            let d = if semi { b';' } else { b',' };
            let want = with_csv(&data, d);
            for step in [step, 1 << 20] {
                let (got, _) = with_rows(&data, d, step);
                let fields = |r: &Rows| r.iter().map(|x| x.1.clone()).collect::<Vec<_>>();
                prop_assert_eq!(fields(&got), fields(&want), "{:?}", String::from_utf8_lossy(&data));
                // `csv` gives the line where its search for the row began (before blank lines,
                // and before the `\n` of a `\r\n`); this reader the row's own line.
                for (g, w) in got.iter().zip(&want) {
                    prop_assert!(g.0 >= w.0, "{:?}", String::from_utf8_lossy(&data));
                }
            }
        }
    }

    #[test]
    fn plain_rows_quoted_rows_and_bad_rows() {
        let text = b"\xef\xbb\xbftime_s , v\r\n\n0,\"a,\"\"b\"\"\nc\"\r\n1,\xff\n2, 3 \n";
        let (rows, trace) = with_rows(text, b',', 3);
        let s = |v: &[&str]| Some(v.iter().map(|x| x.to_string()).collect::<Vec<_>>());
        assert_eq!(
            rows,
            vec![
                (1, s(&["time_s", "v"])),
                (3, s(&["0", "a,\"b\"\nc"])),
                (5, None),
                (6, s(&["2", "3"])),
            ]
        );
        let fields = |r: &Rows| r.iter().map(|x| x.1.clone()).collect::<Vec<_>>();
        assert_eq!(fields(&rows), fields(&with_csv(text, b',')));
        assert!(
            trace.warnings[0].starts_with("t: line 5: unreadable row skipped: invalid utf-8"),
            "{:?}",
            trace.warnings
        );
    }

    #[test]
    fn a_long_line_stops_reading_and_keeps_the_rows_before() {
        let mut text = b"a,b\n1,2\n".to_vec();
        text.extend(std::iter::repeat_n(b'9', 100));
        text.extend(b"\n3,4\n");
        let mut rdr = RowReader::new(text.as_slice(), b',', 50);
        let mut trace = Trace::new("t");
        assert_eq!(rdr.header().unwrap(), ["a", "b"]);
        assert_eq!(rdr.next_row(&mut trace, "t"), Row::Read);
        assert_eq!(rdr.next_row(&mut trace, "t"), Row::End);
        assert_eq!(rdr.next_row(&mut trace, "t"), Row::End);
        assert_eq!(
            trace.warnings,
            ["t: after line 2: reading stopped: line 3 is longer than 50 bytes; the rows before are kept"]
        );
    }

    #[test]
    fn a_row_costs_no_allocation_once_the_buffers_are_grown() {
        let text = "t,v\n".to_string() + &"0.1,2.5\n".repeat(100_000);
        let mut rdr = RowReader::new(text.as_bytes(), b',', MAX_LINE_BYTES);
        let mut trace = Trace::new("t");
        rdr.header().unwrap();
        let (cap, fields) = (rdr.buf.capacity(), rdr.bounds.capacity());
        assert_eq!(cap, 2 * BLOCK);
        let mut n = 0;
        while rdr.next_row(&mut trace, "t") == Row::Read {
            n += 1;
        }
        assert_eq!(n, 100_000);
        assert_eq!((rdr.buf.capacity(), rdr.bounds.capacity()), (cap, fields));
    }
}
