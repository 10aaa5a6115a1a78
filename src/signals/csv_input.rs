//! CSV input: the canonical layout, and any other layout through a column map
//! (`config/inputs/NAME.toml`: header name, target input, unit or scale).
//!
//! Bad cells do not stop a file: each is reported with file, line and column, and the rest of
//! the data is kept.

use std::path::Path;

use crate::signals::channel::Channel;
use crate::signals::column_map::{column_conversion, conversion};
pub use crate::signals::column_map::{ColumnMap, ColumnSpec, CsvError};
use crate::signals::long_format;
use crate::signals::plain_rows::PlainRows;
use crate::signals::rows::{Row, RowReader};
use crate::signals::trace::Trace;
use crate::signals::units::Affine;

/// Longest accepted file (bytes): a hostile file must not exhaust memory.
const MAX_FILE_BYTES: u64 = 2 << 30;
pub use crate::signals::rows::MAX_LINE_BYTES;

/// Reads a CSV file through `map` into a trace of timed samples.
pub fn read_csv(
    path: &Path,
    map: &ColumnMap,
    vehicle_density_kg_per_l: f64,
) -> Result<Trace, CsvError> {
    let (file, p, len) = open_file(path)?;
    read_csv_with(file, &p, map, vehicle_density_kg_per_l, true, Some(len))
}

/// [`read_csv`] opened, not read ([`CsvOpen`]): a wide file is then read row by row, its
/// series sized for at most `window_rows` rows (a reader that drops the samples it has used
/// needs no room for the whole file).
pub(crate) fn open_csv_file<'m>(
    path: &Path,
    map: &'m ColumnMap,
    vehicle_density_kg_per_l: f64,
    window_rows: usize,
) -> Result<CsvOpen<'m, std::fs::File>, CsvError> {
    let (file, p, len) = open_file(path)?;
    let size = Some((len, window_rows));
    open_csv(file, &p, map, vehicle_density_kg_per_l, true, size)
}

/// The file at `path` opened, its name in messages and its length, refused above
/// [`MAX_FILE_BYTES`].
fn open_file(path: &Path) -> Result<(std::fs::File, String, u64), CsvError> {
    let p = path.display().to_string();
    let meta = std::fs::metadata(path).map_err(|source| CsvError::Io {
        path: p.clone(),
        source,
    })?;
    if meta.len() > MAX_FILE_BYTES {
        return Err(CsvError::Format {
            path: p,
            message: format!(
                "{} bytes is larger than the 2 GiB limit; split the file",
                meta.len()
            ),
        });
    }
    let file = std::fs::File::open(path).map_err(|source| CsvError::Io {
        path: p.clone(),
        source,
    })?;
    Ok((file, p, meta.len()))
}

/// Reads CSV text from any reader; `origin` names it in messages.
pub fn read_csv_from<R: std::io::Read>(
    reader: R,
    origin: &str,
    map: &ColumnMap,
    vehicle_density_kg_per_l: f64,
) -> Result<Trace, CsvError> {
    read_csv_with(reader, origin, map, vehicle_density_kg_per_l, true, None)
}

/// [`read_csv_from`], with the plain rows read in one pass ([`PlainRows`]) or (`plain` false,
/// for the tests that hold the two paths to the same trace) every row by the general path;
/// `file_bytes`, where the length is known, sizes the series before they are filled
/// ([`rows_estimate`]).
fn read_csv_with<R: std::io::Read>(
    reader: R,
    origin: &str,
    map: &ColumnMap,
    vehicle_density_kg_per_l: f64,
    plain: bool,
    file_bytes: Option<u64>,
) -> Result<Trace, CsvError> {
    let size = file_bytes.map(|len| (len, usize::MAX));
    match open_csv(reader, origin, map, vehicle_density_kg_per_l, plain, size)? {
        CsvOpen::Whole(t) => Ok(t),
        CsvOpen::Rows(mut rows, mut trace) => {
            while rows.read_rows(&mut trace, usize::MAX) {}
            let any_speed = !trace.series(Channel::Speed).is_empty();
            rows.finish(&trace, any_speed)?;
            long_format::apply_limits(&mut trace, map);
            Ok(trace)
        }
    }
}

/// A CSV input opened: a long-format OBD export read whole, or a wide file (one row per time)
/// with its header read, ready to be read row by row ([`WideCsv::read_rows`]) into the trace
/// that holds what the header said (notes, warnings).
pub(crate) enum CsvOpen<'m, R: std::io::Read> {
    Whole(Trace),
    Rows(Box<WideCsv<'m, R>>, Trace),
}

/// A wide CSV file being read: the row reader, the columns it reads and how, and the last
/// row's time.
pub(crate) struct WideCsv<'m, R: std::io::Read> {
    origin: String,
    map: &'m ColumnMap,
    rdr: RowReader<std::io::BufReader<R>>,
    plain: Option<PlainRows>,
    plain_cols: Vec<PlainColumn<'m>>,
    /// (channel, column index, conversion, header) of every read column.
    cols: Vec<(Option<Channel>, usize, Affine, &'m str)>,
    time_idx: usize,
    clock: long_format::TimeReader,
    decimal_comma: bool,
    last_t: f64,
}

/// A format error of `origin`.
fn format_error(origin: &str, message: String) -> CsvError {
    CsvError::Format {
        path: origin.to_string(),
        message,
    }
}

/// Opens CSV text from `reader` (see [`CsvOpen`]); `origin` names it in messages, `plain` as
/// [`read_csv_with`] takes it; `size`, the file's length (bytes) and the most rows to make
/// room for, where the length is known.
pub(crate) fn open_csv<'m, R: std::io::Read>(
    reader: R,
    origin: &str,
    map: &'m ColumnMap,
    vehicle_density_kg_per_l: f64,
    plain: bool,
    size: Option<(u64, usize)>,
) -> Result<CsvOpen<'m, R>, CsvError> {
    let fmt = |message: String| format_error(origin, message);
    // OBD-app exports: a long-format file read without a map gets the built-in long map.
    let mut peek = std::io::BufReader::with_capacity(1 << 16, reader);
    let head = std::io::BufRead::fill_buf(&mut peek)
        .map(<[u8]>::to_vec)
        .unwrap_or_default();
    let auto_map;
    let auto =
        map.long.is_none() && long_format::looks_long(&head) && *map == ColumnMap::canonical();
    let long_map = if auto {
        auto_map = long_format::builtin_long_map();
        &auto_map
    } else {
        map
    };
    if let Some(layout) = &long_map.long {
        let map = long_map;
        let delimiter = map
            .delimiter
            .map_or_else(|| long_format::sniff_delimiter(&head), |d| d as u8);
        let mut t = long_format::read_long(
            peek,
            origin,
            map,
            layout,
            delimiter,
            vehicle_density_kg_per_l,
        )?;
        if auto {
            t.notes.insert(0, format!("{origin}: a long-format OBD export (one row per PID sample): read with the built-in car-scanner column map (--inputs to use another)"));
        }
        return Ok(CsvOpen::Whole(t));
    }
    let delimiter = map.delimiter.map_or(b',', |d| d as u8);
    let decimal_comma = map.decimal_comma || delimiter != b',';
    let mut rdr = RowReader::new(peek, delimiter, MAX_LINE_BYTES);
    let header_row = rdr
        .header()
        .map_err(|e| fmt(format!("line 1: cannot read the header: {e}")))?;
    if header_row.iter().all(String::is_empty) {
        return Err(fmt(
            "empty: no header line; a CSV input starts with a header such as time_s,speed_kph,fuel_rate_gps"
                .into(),
        ));
    }
    let headers: Vec<&str> = header_row.iter().map(String::as_str).collect();
    let density = map
        .fuel_density_kg_per_l
        .unwrap_or(vehicle_density_kg_per_l);
    // (canonical name, column index, conversion, header)
    let mut cols: Vec<(Option<Channel>, usize, Affine, &str)> = Vec::new();
    let mut time_col = None;
    let mut time_unit = None;
    for (name, s) in &map.columns {
        // The exact header, or one that adds its unit in parentheses (`Speed (OBD)(mph)`).
        let Some((idx, header_unit)) = long_format::find_header(headers.iter().copied(), &s.header)
        else {
            continue;
        };
        let header_unit = header_unit.map(|u| long_format::obd_unit(&u));
        let unit = match s.unit.as_ref().or(header_unit.as_ref()) {
            Some(u) => conversion(name, u, density)
                .ok_or_else(|| fmt(format!("column `{}`: unknown unit `{u}`", s.header)))?,
            None => Affine::IDENTITY,
        };
        if name == "time_s" {
            time_unit = s.unit.clone();
        }
        let conv = column_conversion(unit, s.scale, s.offset);
        if name == "time_s" {
            time_col = Some((idx, conv));
        } else {
            cols.push((Channel::from_column(name), idx, conv, s.header.as_str()));
        }
    }
    let Some((time_idx, tconv)) = time_col else {
        return Err(fmt(format!(
            "no time column `{}` in the header; name the time column in a column map (--inputs){}",
            map.columns
                .get("time_s")
                .map_or("time_s", |s| s.header.as_str()),
            long_format::hint_for_headers(headers.iter().copied())
                .map_or(String::new(), |h| format!("; {h}"))
        )));
    };
    let clock = long_format::TimeReader::new(
        time_unit.as_deref(),
        tconv.scale,
        tconv.offset,
        decimal_comma,
    );
    let mut maf_note = None;
    if let Some(m) = &map.fuel_from_maf {
        let found = long_format::find_header(headers.iter().copied(), &m.header);
        if let (false, Some((idx, hu))) =
            (cols.iter().any(|c| c.0 == Some(Channel::FuelRate)), found)
        {
            let unit = m.unit.clone().or(hu).unwrap_or_default();
            let k = long_format::maf_gps_per_unit(&unit).ok_or_else(|| {
                fmt(format!(
                    "column `{}`: unknown mass-flow unit `{unit}`",
                    m.header
                ))
            })?;
            cols.push((
                Some(Channel::FuelRate),
                idx,
                Affine::new(k / m.air_fuel_ratio, 0.0),
                m.header.as_str(),
            ));
            maf_note = Some(m.note(origin, headers[idx]));
        }
    }
    if !cols.iter().any(|c| c.0 == Some(Channel::Speed)) {
        return Err(fmt(format!(
            "no speed column `{}` in the header; speed is the one input the model cannot do without",
            map.columns.get("speed_kph").map_or("speed_kph", |s| s.header.as_str())
        )));
    }
    let mut trace = Trace::new(origin);
    trace.fuel_from_maf = maf_note;
    let warn = |trace: &mut Trace, msg: String| trace.warn(format!("{origin}: {msg}"));
    if *map == ColumnMap::canonical() {
        for (i, h) in headers.iter().copied().enumerate() {
            if h.is_empty() || map.columns.values().any(|s| s.header == h) {
                continue;
            }
            let hint = match nearest_column(h) {
                Some(c) => format!("did you mean `{c}`?"),
                None => "not a fueltwin column (see the README's canonical CSV)".to_string(),
            };
            warn(
                &mut trace,
                format!(
                    "line 1, column {}: unknown column `{h}` is ignored; {hint} (rename it, or map it with --inputs)",
                    i + 1
                ),
            );
        }
    }
    if let Some((len, most_rows)) = size {
        let read: Vec<Channel> = cols.iter().filter_map(|c| c.0).collect();
        let rows = rows_estimate(&head, len, read.len()).min(most_rows);
        for &ch in &read {
            trace.reserve(ch, rows);
        }
    }
    let plain_cols: Vec<PlainColumn> = cols
        .iter()
        .filter_map(|&(ch, field, conv, header)| {
            Some(PlainColumn {
                ch: ch?,
                field,
                conv,
                header,
                range: ch?.valid_range(),
            })
        })
        .collect();
    let read_cols = plain_cols.iter().map(|c| c.field);
    let plain = PlainRows::plan(
        headers.len(),
        std::iter::once(time_idx).chain(read_cols),
        delimiter,
        decimal_comma,
        clock.reads_clock(),
        &map.missing,
        MAX_LINE_BYTES,
    )
    .filter(|_| plain);
    let rows = WideCsv {
        origin: origin.to_string(),
        map,
        rdr,
        plain,
        plain_cols,
        cols,
        time_idx,
        clock,
        decimal_comma,
        last_t: f64::NEG_INFINITY,
    };
    Ok(CsvOpen::Rows(Box::new(rows), trace))
}

impl<R: std::io::Read> WideCsv<'_, R> {
    /// Reads rows into `trace` until it holds `max_rows` more or the file ends; `false` at the
    /// end. Every row a warning names keeps its line number, however the file is cut.
    pub fn read_rows(&mut self, trace: &mut Trace, max_rows: usize) -> bool {
        let origin = self.origin.as_str();
        let map = self.map;
        let decimal_comma = self.decimal_comma;
        let time_idx = self.time_idx;
        let (rdr, clock) = (&mut self.rdr, &mut self.clock);
        let warn = |trace: &mut Trace, msg: String| trace.warn(format!("{origin}: {msg}"));
        let until = trace.rows.saturating_add(max_rows);
        loop {
            if trace.rows >= until {
                return true;
            }
            // The common row in one pass; anything else (left unread) by the general path below.
            if let Some(p) = self.plain.as_mut() {
                let n = rdr.pending().and_then(|b| p.parse(b));
                if let Some(n) = n.filter(|_| !p.value(time_idx).is_nan()) {
                    rdr.consume_plain(n);
                    let line = rdr.line();
                    let t = clock.seconds(p.value(time_idx));
                    if t <= self.last_t {
                        warn(trace, time_does_not_increase(line, t, self.last_t));
                        continue;
                    }
                    self.last_t = t;
                    trace.rows += 1;
                    for &PlainColumn {
                        ch,
                        field,
                        conv,
                        header,
                        range: (lo, hi),
                    } in &self.plain_cols
                    {
                        let v = p.value(field);
                        if v.is_nan() {
                            // An empty cell: no sample of this column in this row.
                            continue;
                        }
                        let value = conv.apply(v);
                        if (lo..=hi).contains(&value) {
                            trace.push(ch, t, value);
                        } else {
                            let place = || format!("{origin}: line {line}, column `{header}`");
                            trace.push_in_range(ch, t, value, place, "cell");
                        }
                    }
                    continue;
                }
            }
            match rdr.next_row(trace, origin) {
                Row::Read => {}
                Row::Skipped => continue,
                Row::End => return false,
            }
            let line = rdr.line();
            let record = rdr.record();
            let cell = record.get_bytes(time_idx).unwrap_or(b"");
            let t = match clock.read_bytes(cell) {
                Some(t) => t,
                None => {
                    let cell = String::from_utf8_lossy(cell);
                    warn(
                        trace,
                        format!("line {line}: time `{cell}` is not a number; row skipped"),
                    );
                    continue;
                }
            };
            if t <= self.last_t {
                warn(trace, time_does_not_increase(line, t, self.last_t));
                continue;
            }
            self.last_t = t;
            trace.rows += 1;
            for &(ch, idx, conv, header) in &self.cols {
                let Some(ch) = ch else { continue };
                // Bytes: the row was checked as UTF-8 when it was read, a cell needs no check.
                let raw = record.get_bytes(idx).unwrap_or(b"");
                if raw.is_empty() || map.missing.iter().any(|m| m.as_bytes() == raw) {
                    continue;
                }
                let parsed = match raw {
                    b"true" | b"TRUE" | b"on" => Some(1.0),
                    b"false" | b"FALSE" | b"off" => Some(0.0),
                    _ => long_format::parse_number_bytes(raw, decimal_comma),
                };
                let Some(value) = parsed.filter(|v| v.is_finite()).map(|v| conv.apply(v)) else {
                    let raw = String::from_utf8_lossy(raw);
                    warn(
                        trace,
                        format!(
                            "line {line}, column `{header}`: `{raw}` is not a number; cell ignored"
                        ),
                    );
                    continue;
                };
                let place = || format!("{origin}: line {line}, column `{header}`");
                trace.push_in_range(ch, t, value, place, "cell");
            }
        }
    }

    /// Time of the last row read (s; −∞ before the first): every row still to come is later.
    pub fn last_time_s(&self) -> f64 {
        self.last_t
    }

    /// The checks once the file is read: some row, and (`any_speed`) some speed sample.
    pub fn finish(&self, trace: &Trace, any_speed: bool) -> Result<(), CsvError> {
        if trace.rows == 0 {
            return Err(format_error(&self.origin, "no data rows".into()));
        }
        if !any_speed {
            return Err(format_error(
                &self.origin,
                "the speed column holds no valid sample".into(),
            ));
        }
        Ok(())
    }
}

/// About how many samples each of `channels` series will hold in a file of `file_bytes` bytes
/// that starts with `head`: its rows, from the lines in `head` (its first buffer), capped so
/// that the room made is at most four times the file's size in all (a sparse column, an
/// overestimate and a wide file cost address space, not memory: the pages are not touched).
fn rows_estimate(head: &[u8], file_bytes: u64, channels: usize) -> usize {
    let lines = head.iter().filter(|&&b| b == b'\n').count().max(1) as u64;
    let rows = if head.len() as u64 >= file_bytes {
        lines
    } else {
        // Lines so far scaled to the whole file, and a little over for lines that are shorter.
        (file_bytes * lines / head.len().max(1) as u64) * 21 / 20 + 16
    };
    let sample_bytes = std::mem::size_of::<(f64, f64)>() as u64;
    let cap = 4 * file_bytes / sample_bytes / channels.max(1) as u64;
    usize::try_from(rows.min(cap)).unwrap_or(0)
}

/// A column the plain-row path reads: its channel, its field in the row, its conversion to the
/// channel's unit, its header (for warnings) and the channel's valid range, looked up once.
#[derive(Clone, Copy)]
struct PlainColumn<'a> {
    ch: Channel,
    field: usize,
    conv: Affine,
    header: &'a str,
    range: (f64, f64),
}

/// The warning for a row at `line` whose time `t` does not come after the one before (s).
fn time_does_not_increase(line: usize, t: f64, last_t: f64) -> String {
    format!("line {line}: time {t} s does not increase (previous {last_t} s); row skipped")
}

/// Levenshtein distance between two strings (by character).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let up = row[j + 1];
            row[j + 1] = (diag + usize::from(ca != cb)).min(row[j] + 1).min(up + 1);
            diag = up;
        }
    }
    row[b.len()]
}

/// The canonical column nearest to `header` by edit distance (case-insensitive), if it is near
/// enough to be a likely misspelling: at most half the longer name's length.
pub fn nearest_column(header: &str) -> Option<&'static str> {
    let h = header.to_ascii_lowercase();
    std::iter::once("time_s")
        .chain(Channel::ALL.iter().map(|c| c.column()))
        .map(|c| (edit_distance(&h, c), c))
        .filter(|(d, c)| *d <= h.chars().count().max(c.len()) / 2)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_rows_estimate_scales_the_first_buffer_and_is_capped() {
        let head = b"time_s,speed_kph\n0.0,1.0\n0.1,2.0\n0.2,3.0\n";
        // The whole file in the first buffer: its lines (the header's too: a little over).
        assert_eq!(super::rows_estimate(head, head.len() as u64, 1), 4);
        // A file 1,000 times as long: its lines scaled, 5 % and 16 over.
        let len = head.len() as u64 * 1000;
        assert_eq!(super::rows_estimate(head, len, 1), 4000 * 21 / 20 + 16);
        // Never more room than four times the file's bytes in all.
        let wide = super::rows_estimate(head, len, 1000);
        assert_eq!(wide, (4 * len / 16 / 1000) as usize);
        assert_eq!(super::rows_estimate(b"", 0, 3), 0);
    }

    #[test]
    fn unknown_columns_are_warned_with_the_nearest_name() {
        assert_eq!(nearest_column("fuel_gps"), Some("fuel_rate_gps"));
        assert_eq!(nearest_column("Speed_kph"), Some("speed_kph"));
        assert_eq!(nearest_column("xyzzy"), None);
        let t = read_csv_from(
            "time_s,speed_kph,fuel_gps\n0,1,0.5\n0.1,2,0.5\n".as_bytes(),
            "t.csv",
            &ColumnMap::canonical(),
            0.745,
        )
        .unwrap();
        assert!(
            t.warnings
                .iter()
                .any(|w| w.contains("`fuel_gps`") && w.contains("fuel_rate_gps")),
            "{:?}",
            t.warnings
        );
    }

    use super::*;

    /// The plain rows read in one pass give the trace the general path gives, warnings and
    /// all: random files of plain rows mixed with every kind of row that is not plain (blanks,
    /// quotes, signs alone, exponents, letters, short and long rows, `\r\n`, times that go
    /// back, 20-digit and 2^53 cells, non-ASCII, blank lines), read through a reader that hands
    /// out a few bytes at a time so that rows straddle the refills.
    #[test]
    fn plain_rows_read_as_the_general_path_reads_them() {
        struct Trickle<'a>(&'a [u8], usize);
        impl std::io::Read for Trickle<'_> {
            fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
                let n = self.1.min(buf.len()).min(self.0.len());
                buf[..n].copy_from_slice(&self.0[..n]);
                self.0 = &self.0[n..];
                Ok(n)
            }
        }
        let odd = [
            " 5",
            " ",
            "NA",
            "abc",
            "1e3",
            "-",
            "+",
            "+3",
            "\"7\"",
            "1.2.3",
            "-0",
            ".5",
            "5.",
            "true",
            "",
            "12345678901234567890",
            "9007199254740993",
            "é",
            "999",
            "-999",
            "1\r2",
            "0.000000",
        ];
        let mut rng = crate::numeric::rng::Rng::new(11);
        for round in 0..40 {
            let mut text =
                String::from("time_s,speed_kph,grade_pct,coolant_c,note,fuel_rate_gps\n");
            let mut t = 0.0;
            for _ in 0..400 {
                t += 0.1;
                let mut cells: Vec<String> = vec![
                    format!("{t:.1}"),
                    format!("{:.4}", rng.uniform() * 120.0),
                    format!("{:.3}", rng.uniform() * 10.0 - 5.0),
                    format!("{:.2}", rng.uniform() * 150.0 - 40.0),
                    "x".into(),
                    format!("{:.5}", rng.uniform() * 3.0),
                ];
                if rng.uniform() < 0.2 {
                    let j = (rng.next_u64() % 6) as usize;
                    cells[j] = odd[(rng.next_u64() % odd.len() as u64) as usize].into();
                }
                if rng.uniform() < 0.03 {
                    cells.truncate(1 + (rng.next_u64() % 5) as usize);
                }
                if rng.uniform() < 0.03 {
                    cells.push("extra".into());
                }
                if rng.uniform() < 0.02 {
                    cells[0] = format!("{:.1}", t - 0.5);
                }
                text.push_str(&cells.join(","));
                text.push_str(match rng.next_u64() % 10 {
                    0 => "\r\n",
                    1 => "\n\n",
                    _ => "\n",
                });
            }
            let step = [3, 17, 64, 1000, 1 << 16][round % 5];
            let read = |plain| {
                let r = Trickle(text.as_bytes(), step);
                format!(
                    "{:?}",
                    read_csv_with(r, "t.csv", &ColumnMap::canonical(), 0.745, plain, None)
                )
            };
            assert_eq!(read(true), read(false), "round {round}");
        }
    }

    #[test]
    fn canonical_with_bad_cells_keeps_the_rest() {
        let text = "time_s,speed_kph,coolant_c,fuel_rate_gps\n0,0,20,0.2\n0.1,abc,20,0.2\n0.1,1,20,0.3\n0.2,2,999,0.4\n";
        let t = read_csv_from(text.as_bytes(), "t.csv", &ColumnMap::canonical(), 0.745).unwrap();
        assert_eq!(t.rows, 3, "{:?}", t.warnings);
        assert_eq!(t.series(Channel::Speed).len(), 2);
        assert_eq!(t.series(Channel::FuelRate).len(), 3);
        assert_eq!(t.warning_count, 3, "{:?}", t.warnings);
        assert!(t.warnings[0].contains("line 3"), "{:?}", t.warnings);
        assert!(t
            .warnings
            .iter()
            .any(|w| w.contains("coolant_c") && w.contains("999")));
    }

    #[test]
    fn an_endless_line_stops_reading_but_keeps_the_rows_before() {
        let mut text = String::from("time_s,speed_kph\n0,1\n0.1,2\n");
        text.push_str(&"9".repeat(MAX_LINE_BYTES + 10));
        let t = read_csv_from(text.as_bytes(), "t.csv", &ColumnMap::canonical(), 0.745).unwrap();
        assert_eq!(t.rows, 2);
        assert!(
            t.warnings.iter().any(|w| w.contains("longer than")),
            "{:?}",
            t.warnings
        );
    }

    #[test]
    fn missing_speed_is_an_error_that_says_what_to_do() {
        let e = read_csv_from(
            "time_s,x\n0,1\n".as_bytes(),
            "t.csv",
            &ColumnMap::canonical(),
            0.745,
        )
        .unwrap_err();
        assert!(e.to_string().contains("speed"), "{e}");
    }

    #[test]
    fn units_convert() {
        let mut map = ColumnMap::canonical();
        map.columns.insert(
            "speed_kph".into(),
            ColumnSpec {
                header: "v".into(),
                unit: Some("mph".into()),
                scale: None,
                offset: None,
                stale_after_s: None,
            },
        );
        map.columns.insert(
            "fuel_rate_gps".into(),
            ColumnSpec {
                header: "f".into(),
                unit: Some("cm3/s".into()),
                scale: None,
                offset: None,
                stale_after_s: None,
            },
        );
        let t = read_csv_from("time_s,v,f\n0,10,1\n".as_bytes(), "t", &map, 0.75).unwrap();
        assert!((t.series(Channel::Speed)[0].1 - 16.09344).abs() < 1e-9);
        assert!((t.series(Channel::FuelRate)[0].1 - 0.75).abs() < 1e-12);
    }
}
