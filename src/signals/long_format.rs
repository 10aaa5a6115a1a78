//! OBD-II app exports: the long layout (one row per PID sample: time, PID name, value, unit, as
//! Car Scanner writes `"SECONDS";"PID";"VALUE";"UNITS"`), and the helpers the wide reader
//! ([`crate::signals::csv_input`]) borrows for app layouts such as Torque Pro's: clock times
//! (`15-Dec-2026 10:01:02.123`), decimal commas, `-` for a missing value, a unit written in the
//! header (`Speed (OBD)(km/h)`), the `℃`/`℉` signs, and the fuel rate derived from the mass air
//! flow where the map asks for it ([`MafFuel`](crate::signals::column_map::MafFuel)).
//!
//! Why a long reader and not a pivot to a wide table first: OBD-II apps poll one PID after
//! another over a slow serial link, so each PID has its own times (Car Scanner reaches about
//! 0.3 to 1 Hz per PID with a dozen PIDs). Each sample goes into its channel at its own time,
//! and the trace's resampler ([`crate::signals::trace`]) puts them on the 100 ms grid: it
//! interpolates a continuous channel between samples that are closer than the channel's
//! staleness limit, holds a discrete one, and reports a channel whose latest sample is older
//! than the limit as missing (its age in the `age_*_s` columns), so a dropped Bluetooth link
//! shows as a gap rather than as invented values.
//!
//! Bad rows do not stop a file: each is reported with file and line, the rest is kept; PIDs the
//! map does not know are listed in one warning with their sample counts.

use std::collections::{BTreeMap, HashMap};
use std::io::Read;

use crate::signals::channel::{Channel, CHANNEL_COUNT};
pub use crate::signals::column_map::LongLayout;
use crate::signals::column_map::{column_conversion, ColumnMap, CsvError};
use crate::signals::rows::{Row, RowReader, MAX_LINE_BYTES};
use crate::signals::trace::Trace;
use crate::signals::units::{self, Affine};
pub use crate::signals::units::{maf_gps_per_unit, obd_unit};

/// (scale, offset) from an app's unit to the canonical unit of `ch`.
pub fn app_unit_conversion(ch: Channel, unit: &str, density_kg_per_l: f64) -> Option<Affine> {
    units::unit_conversion(ch, &obd_unit(unit), density_kg_per_l)
}

/// A number as an app writes it: with a decimal comma where `decimal_comma` (`12,5`), `None`
/// for text or a non-finite value.
pub fn parse_number(raw: &str, decimal_comma: bool) -> Option<f64> {
    parse_plain_decimal(raw.as_bytes(), decimal_comma)
        .or_else(|| parse_number_general(raw, decimal_comma))
}

/// [`parse_number`] of a cell's bytes (the CSV reader's cells are bytes of a row already
/// checked as UTF-8): the plain decimal without a UTF-8 check, anything else as text.
#[inline]
pub fn parse_number_bytes(raw: &[u8], decimal_comma: bool) -> Option<f64> {
    parse_plain_decimal(raw, decimal_comma).or_else(|| {
        std::str::from_utf8(raw)
            .ok()
            .and_then(|s| parse_number_general(s, decimal_comma))
    })
}

/// [`parse_number`] through the general parser: any number `str::parse` reads, after trimming
/// and with the first comma as the point where `decimal_comma`.
fn parse_number_general(raw: &str, decimal_comma: bool) -> Option<f64> {
    let s = raw.trim();
    let v = if decimal_comma && s.contains(',') {
        s.replacen(',', ".", 1).parse::<f64>().ok()
    } else {
        s.parse::<f64>().ok()
    };
    v.filter(|v| v.is_finite())
}

/// Powers of ten that an `f64` holds exactly (10^0 to 10^22).
const EXACT_POWERS_OF_TEN: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The common case of [`parse_number`] without the general parser: `[+-]digits[.digits]`
/// (the point a comma where `decimal_comma`) in at most 19 bytes after the sign, with a value
/// below 2^53; `None` for anything else, which the general parser takes.
#[inline]
fn parse_plain_decimal(s: &[u8], decimal_comma: bool) -> Option<f64> {
    scan_plain_decimal(s, decimal_comma)
        .filter(|&(_, n)| n == s.len())
        .map(|(v, _)| v)
}

/// The plain decimal at the start of `s`: its value and its length in bytes, what follows it
/// left to the caller (the whole cell for [`parse_plain_decimal`], a delimiter or the line end
/// for the one-pass row reader, [`crate::signals::plain_rows`]). `[+-]digits[.digits]` (the
/// point a comma where `decimal_comma`) in at most 19 bytes after the sign, with a value below
/// 2^53; `None` where `s` does not start with one.
///
/// The value is `m / 10^k` with the digits as the integer m and k digits after the point:
/// both exact in an `f64` within those bounds (k ≤ 18), so the one division rounds
/// correctly, giving the same bits as `str::parse` (tested against it). A logger's CSV is
/// nearly all such cells, and this is a few times quicker than the general parser on them.
#[inline(always)]
pub(crate) fn scan_plain_decimal(s: &[u8], decimal_comma: bool) -> Option<(f64, usize)> {
    let (neg, body) = match s.first() {
        Some(b'-') => (true, 1),
        Some(b'+') => (false, 1),
        _ => (false, 0),
    };
    // One pass: the digits before the point into m, then the point (at most one), then the
    // digits after it. Two loops, so that a digit costs no test of whether the point has been
    // seen; wrapping, as more than 19 digits are refused after the run.
    let mut i = body;
    let mut m = digit_run(s, &mut i, 0);
    let mut k = 0;
    let mut point = false;
    if let Some(&b) = s.get(i) {
        if b == b'.' || (decimal_comma && b == b',') {
            point = true;
            i += 1;
            let from = i;
            m = digit_run(s, &mut i, m);
            k = i - from;
        }
    }
    let len = i - body;
    if len > 19 || len == usize::from(point) || m >= 1 << 53 {
        return None;
    }
    let v = m as f64 / EXACT_POWERS_OF_TEN[k];
    Some((if neg { -v } else { v }, i))
}

/// The run of decimal digits at `s[*i..]` appended to `m` (m·10^n + the digits as an integer,
/// wrapping), `*i` moved past them.
#[inline(always)]
fn digit_run(s: &[u8], i: &mut usize, mut m: u64) -> u64 {
    while let Some(&b) = s.get(*i) {
        let d = b.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        m = m.wrapping_mul(10).wrapping_add(u64::from(d));
        *i += 1;
    }
    m
}

/// Where `want` is among `headers`: the exact header, else one that adds the unit in
/// parentheses (`Speed (OBD)` finds `Speed (OBD)(km/h)`, as Torque Pro writes the unit the user
/// chose), with that unit.
pub fn find_header<'a>(
    headers: impl IntoIterator<Item = &'a str> + Clone,
    want: &str,
) -> Option<(usize, Option<String>)> {
    if let Some(i) = headers.clone().into_iter().position(|h| h == want) {
        return Some((i, None));
    }
    headers.into_iter().enumerate().find_map(|(i, h)| {
        let rest = h.strip_prefix(want)?.trim_start();
        let unit = rest.strip_prefix('(')?.strip_suffix(')')?;
        (!unit.contains(['(', ')'])).then(|| (i, Some(unit.to_string())))
    })
}

/// Days from 1970-01-01 to a civil date (proleptic Gregorian), by counting whole 400-year eras
/// (146,097 days each) and the days of the year from 1 March, so that a leap day is the last
/// day of its year.
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// A month's number from its English three-letter name.
fn month(name: &str) -> Option<i64> {
    let names = [
        "jan", "feb", "mar", "apr", "may", "jun", "jul", "aug", "sep", "oct", "nov", "dec",
    ];
    let n = name.get(..3)?.to_ascii_lowercase();
    names.iter().position(|m| *m == n).map(|i| i as i64 + 1)
}

/// A clock time as apps write it, in seconds: `HH:MM:SS(.fff)` alone (seconds of the day), or
/// after a date `dd-Mon-yyyy` (Torque Pro's Device Time) or `yyyy-mm-dd` (ISO, `T` or a space
/// between), as seconds since 1970-01-01 on the same clock. `None` where it is not one.
pub fn parse_clock(text: &str) -> Option<(f64, bool)> {
    let mut day: Option<i64> = None;
    let mut secs: Option<f64> = None;
    for tok in text.split([' ', 'T']).filter(|t| !t.is_empty()) {
        if tok.contains(':') {
            let tok = tok.trim_end_matches('Z');
            let f: Vec<&str> = tok.split(':').collect();
            if f.len() < 2 || f.len() > 3 {
                return None;
            }
            let h: u32 = f[0].parse().ok()?;
            let m: u32 = f[1].parse().ok()?;
            let s: f64 = match f.get(2) {
                Some(s) => parse_number(s, true)?,
                None => 0.0,
            };
            if h > 23 || m > 59 || !(0.0..61.0).contains(&s) {
                return None;
            }
            secs = Some(f64::from(h) * 3600.0 + f64::from(m) * 60.0 + s);
        } else if tok.contains('-') {
            let f: Vec<&str> = tok.split('-').collect();
            if f.len() != 3 {
                return None;
            }
            let (y, m, d) = if f[0].len() == 4 {
                (f[0].parse().ok()?, f[1].parse().ok()?, f[2].parse().ok()?)
            } else {
                let m = month(f[1]).or_else(|| f[1].parse().ok())?;
                (f[2].parse().ok()?, m, f[0].parse().ok()?)
            };
            if !(1..=12).contains(&m) || !(1..=31).contains(&d) {
                return None;
            }
            day = Some(days_from_civil(y, m, d));
        }
    }
    let s = secs?;
    Some(match day {
        Some(d) => (d as f64 * 86_400.0 + s, true),
        None => (s, false),
    })
}

/// Reads the time column of an app export: a number in the column's unit (a decimal comma
/// allowed), or with unit `clock` a clock time, given as seconds since midnight of the first
/// row's day, so that a trip across midnight keeps counting up.
#[derive(Debug, Clone)]
pub struct TimeReader {
    clock: bool,
    scale: f64,
    offset: f64,
    decimal_comma: bool,
    /// Midnight of the first dated row (s since 1970).
    day0_s: Option<f64>,
    /// Days added to times of the day after one went back by more than half a day.
    rollover_s: f64,
    last_s: Option<f64>,
}

impl TimeReader {
    /// A reader for a time column with `unit` (its (scale, offset) already worked out as
    /// `scale`, `offset`; `clock` reads clock times).
    pub fn new(unit: Option<&str>, scale: f64, offset: f64, decimal_comma: bool) -> Self {
        TimeReader {
            clock: unit.is_some_and(|u| u.trim().eq_ignore_ascii_case("clock")),
            scale,
            offset,
            decimal_comma,
            day0_s: None,
            rollover_s: 0.0,
            last_s: None,
        }
    }

    /// [`TimeReader::read`] of a cell's bytes: a number without a UTF-8 check (the wide
    /// reader's rows were checked when read), a clock time as text.
    #[inline]
    pub fn read_bytes(&mut self, cell: &[u8]) -> Option<f64> {
        if self.clock {
            return self.read(std::str::from_utf8(cell).ok()?);
        }
        Some(self.seconds(parse_number_bytes(cell, self.decimal_comma)?))
    }

    /// The time (s) of a cell already read as the number `value` in the column's unit (not a
    /// clock time: see [`TimeReader::reads_clock`]).
    #[inline]
    pub fn seconds(&mut self, value: f64) -> f64 {
        let t = value * self.scale + self.offset;
        self.last_s = Some(t);
        t
    }

    /// Whether the column holds clock times (read as text), not numbers.
    pub fn reads_clock(&self) -> bool {
        self.clock
    }

    /// The time of one cell (s), `None` where it is not a time.
    pub fn read(&mut self, cell: &str) -> Option<f64> {
        let t = if self.clock {
            let (t, dated) = parse_clock(cell)?;
            if dated {
                let d0 = *self.day0_s.get_or_insert((t / 86_400.0).floor() * 86_400.0);
                t - d0
            } else {
                // Seconds of the day: past midnight the clock starts again from 0.
                if self
                    .last_s
                    .is_some_and(|l| t + self.rollover_s < l - 43_200.0)
                {
                    self.rollover_s += 86_400.0;
                }
                t + self.rollover_s
            }
        } else {
            parse_number(cell, self.decimal_comma)? * self.scale + self.offset
        };
        self.last_s = Some(t);
        Some(t)
    }
}

/// Whether the first line of `head` is a long-format header: a time column (`SECONDS`,
/// `TIME`, ...), a `PID` column and a `VALUE` column, quoted or not, `;` or `,` between.
pub fn looks_long(head: &[u8]) -> bool {
    let text = String::from_utf8_lossy(&head[..head.len().min(4096)]);
    let Some(first) = text.lines().map(str::trim).find(|l| !l.is_empty()) else {
        return false;
    };
    let first = first.trim_start_matches('\u{feff}');
    let fields: Vec<String> = first
        .split([';', ',', '\t'])
        .map(|f| f.trim().trim_matches('"').to_ascii_uppercase())
        .collect();
    let has = |names: &[&str]| fields.iter().any(|f| names.contains(&f.as_str()));
    has(&["PID", "SENSOR", "PARAMETER"])
        && has(&["VALUE"])
        && has(&["SECONDS", "TIME", "TIME_S", "TIMESTAMP"])
}

/// The field separator of a file by its first line: `;` or a tab where there are more of them
/// than commas, else `,`.
pub fn sniff_delimiter(head: &[u8]) -> u8 {
    let line = head.split(|&b| b == b'\n').next().unwrap_or(&[]);
    let count = |c: u8| line.iter().filter(|&&b| b == c).count();
    let (semi, tab, comma) = (count(b';'), count(b'\t'), count(b','));
    if semi > comma && semi >= tab {
        b';'
    } else if tab > comma {
        b'\t'
    } else {
        b','
    }
}

/// The built-in map for long-format exports, which `--format auto` uses for a long-format file
/// read without a column map.
pub fn builtin_long_map() -> ColumnMap {
    ColumnMap::from_toml(
        include_str!("../../config/inputs/car-scanner.toml"),
        "(built-in) car-scanner.toml",
    )
    .expect("the built-in car-scanner map parses (tested)")
}

/// A hint for a wide header that no map names: the shipped map whose time column it has.
pub fn hint_for_headers<'a>(headers: impl IntoIterator<Item = &'a str>) -> Option<&'static str> {
    let hs: Vec<&str> = headers.into_iter().collect();
    if hs.contains(&"Device Time") || hs.contains(&"GPS Time") {
        return Some("it looks like a Torque Pro export: try --inputs torque-pro");
    }
    None
}

/// What a PID of the map feeds: a channel with its fixed (scale, offset) where the map gives a
/// unit, or the MAF.
#[derive(Debug, Clone)]
enum Target {
    Channel {
        ch: Channel,
        unit: Option<String>,
        scale: f64,
        offset: f64,
    },
    Maf,
}

/// Reads a long-format export through `map` (which has a `long` layout) into a trace. `origin`
/// names the file in messages; `density_kg_per_l` converts volumetric fuel rates where the map
/// gives none.
pub fn read_long<R: Read>(
    reader: R,
    origin: &str,
    map: &ColumnMap,
    layout: &LongLayout,
    delimiter: u8,
    density_kg_per_l: f64,
) -> Result<Trace, CsvError> {
    let fmt = |message: String| CsvError::Format {
        path: origin.to_string(),
        message,
    };
    let density = map.fuel_density_kg_per_l.unwrap_or(density_kg_per_l);
    let decimal_comma = map.decimal_comma || delimiter != b',';
    let mut rdr = RowReader::new(reader, delimiter, MAX_LINE_BYTES);
    let header_row = rdr
        .header()
        .map_err(|e| fmt(format!("line 1: cannot read the header: {e}")))?;
    let headers: Vec<&str> = header_row.iter().map(String::as_str).collect();
    let col = |name: &str| {
        headers
            .iter()
            .position(|h| h.trim_start_matches('\u{feff}').eq_ignore_ascii_case(name))
    };
    let time_spec = map
        .columns
        .get("time_s")
        .ok_or_else(|| fmt("the column map has no columns.time_s".into()))?;
    let need = |name: &str, what: &str| {
        col(name).ok_or_else(|| {
            fmt(format!(
                "line 1: no {what} column `{name}` in the header ({}); is this a long-format export for this map?",
                headers.join(", ")
            ))
        })
    };
    let time_idx = need(&time_spec.header, "time")?;
    let pid_idx = need(&layout.pid, "PID")?;
    let value_idx = need(&layout.value, "value")?;
    let unit_idx = col(&layout.unit);
    let (tk, to) = match time_spec.unit.as_deref() {
        None | Some("clock") => (1.0, 0.0),
        Some(u) => match units::norm_unit(u).as_str() {
            "s" => (1.0, 0.0),
            "ms" => (1e-3, 0.0),
            "min" => (60.0, 0.0),
            _ => return Err(fmt(format!("columns.time_s: unknown unit `{u}`"))),
        },
    };
    let mut clock = TimeReader::new(time_spec.unit.as_deref(), tk, to, decimal_comma);

    let mut targets: HashMap<&str, Target> = HashMap::new();
    for (name, s) in &map.columns {
        let Some(ch) = Channel::from_column(name) else {
            continue;
        };
        let unit = match &s.unit {
            Some(u) => app_unit_conversion(ch, u, density)
                .ok_or_else(|| fmt(format!("PID `{}`: unknown unit `{u}`", s.header)))?,
            None => Affine::IDENTITY,
        };
        let Affine {
            scale: k,
            offset: o,
        } = column_conversion(unit, s.scale, s.offset);
        targets.insert(
            s.header.as_str(),
            Target::Channel {
                ch,
                unit: s.unit.clone(),
                scale: k,
                offset: o,
            },
        );
    }
    if let Some(m) = &map.fuel_from_maf {
        targets.entry(m.header.as_str()).or_insert(Target::Maf);
    }

    let mut trace = Trace::new(origin);
    let warn = |trace: &mut Trace, msg: String| trace.warn(format!("{origin}: {msg}"));
    // (PID, row unit) -> conversion of the row's value, or None where the unit is unknown.
    let mut conv: HashMap<(String, String), Option<Affine>> = HashMap::new();
    // PID -> (first line, samples)
    let mut unknown: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    // (time, air g/s, line) of each MAF sample, turned into fuel at the end if no fuel rate is
    // logged; the line names a sample whose fuel rate lies outside the valid range.
    let mut maf: Vec<(f64, f64, usize)> = Vec::new();
    let mut last_t = f64::NEG_INFINITY;
    loop {
        match rdr.next_row(&mut trace, origin) {
            Row::Read => {}
            Row::Skipped => continue,
            Row::End => break,
        }
        let line = rdr.line();
        let record = rdr.record();
        if record.iter().all(str::is_empty) {
            continue;
        }
        let cell = record.get(time_idx).unwrap_or("");
        let Some(t) = clock.read(cell) else {
            warn(
                &mut trace,
                format!("line {line}: time `{cell}` is not a time; row skipped"),
            );
            continue;
        };
        if t < last_t {
            warn(
                &mut trace,
                format!("line {line}: time {t} s goes back (previous {last_t} s); row skipped"),
            );
            continue;
        }
        last_t = t;
        trace.rows += 1;
        let pid = record.get(pid_idx).unwrap_or("");
        let Some(target) = targets.get(pid) else {
            unknown.entry(pid.to_string()).or_insert((line, 0)).1 += 1;
            continue;
        };
        let raw = record.get(value_idx).unwrap_or("");
        if raw.is_empty() || map.missing.iter().any(|m| m == raw) {
            continue;
        }
        let Some(x) = parse_number(raw, decimal_comma) else {
            warn(
                &mut trace,
                format!("line {line}, PID `{pid}`: `{raw}` is not a number; sample ignored"),
            );
            continue;
        };
        let row_unit = unit_idx.and_then(|i| record.get(i)).unwrap_or("");
        match target {
            Target::Maf => {
                let fixed = map.fuel_from_maf.as_ref().and_then(|m| m.unit.as_deref());
                let Some(k) = maf_gps_per_unit(fixed.unwrap_or(row_unit)) else {
                    let key = (pid.to_string(), row_unit.to_string());
                    if conv.insert(key, None).is_none() {
                        warn(
                            &mut trace,
                            format!(
                                "line {line}, PID `{pid}`: unknown mass-flow unit `{row_unit}`; its samples are ignored"
                            ),
                        );
                    }
                    continue;
                };
                maf.push((t, x * k, line));
            }
            &Target::Channel {
                ch,
                ref unit,
                scale,
                offset,
            } => {
                let (k, o) = if unit.is_some() {
                    (scale, offset)
                } else {
                    let key = (pid.to_string(), row_unit.to_string());
                    let known = conv.contains_key(&key);
                    let c = *conv
                        .entry(key)
                        .or_insert_with(|| app_unit_conversion(ch, row_unit, density));
                    match c {
                        Some(a) => (a.scale * scale, a.offset * scale + offset),
                        None => {
                            if !known {
                                warn(
                                    &mut trace,
                                    format!(
                                        "line {line}, PID `{pid}`: unknown unit `{row_unit}` for {}; samples of `{pid}` in `{row_unit}` are ignored (give the unit in the column map)",
                                        ch.column()
                                    ),
                                );
                            }
                            continue;
                        }
                    }
                };
                let place = || format!("{origin}: line {line}, PID `{pid}`");
                trace.push_in_range(ch, t, x * k + o, place, "sample");
            }
        }
    }
    if !unknown.is_empty() {
        let mut list: Vec<_> = unknown.into_iter().collect();
        list.sort_by_key(|(_, (first, _))| *first);
        let n = list.len();
        let shown: Vec<String> = list
            .iter()
            .take(12)
            .map(|(pid, (first, count))| format!("`{pid}` ({count} samples from line {first})"))
            .collect();
        warn(
            &mut trace,
            format!(
                "{n} PID{} not in the column map {}ignored: {}{}; map a PID under [columns] to use it",
                if n == 1 { "" } else { "s" },
                if n == 1 { "is " } else { "are " },
                shown.join(", "),
                if n > 12 {
                    format!(" and {} more", n - 12)
                } else {
                    String::new()
                }
            ),
        );
    }
    if let Some(m) = &map.fuel_from_maf {
        if trace.series(Channel::FuelRate).is_empty() && !maf.is_empty() {
            // fuel_gps = maf_gps / air_fuel_ratio, bounded like every other sample (a MAF of
            // 3,094 g/s made 210 g/s of fuel, found by the obd_long fuzz target).
            for &(t, a, line) in &maf {
                let place = || format!("{origin}: line {line}, PID `{}`", m.header);
                trace.push_in_range(
                    Channel::FuelRate,
                    t,
                    a / m.air_fuel_ratio,
                    place,
                    "fuel rate from the mass air flow",
                );
            }
            trace.fuel_from_maf = Some(m.note(origin, &m.header));
        }
    }
    if trace.rows == 0 {
        return Err(fmt("no data rows".into()));
    }
    apply_limits(&mut trace, map);
    if trace.series(Channel::Speed).is_empty() {
        let speed = map
            .columns
            .get("speed_kph")
            .map_or("speed_kph", |s| s.header.as_str());
        return Err(fmt(format!(
            "no valid sample of the speed PID `{speed}` (the map's columns.speed_kph); speed is the one input the model cannot do without"
        )));
    }
    Ok(trace)
}

/// Gives `trace` the staleness limits of `map` (`columns.NAME.stale_after_s`), and warns for
/// each input sampled so sparsely that it would often read as missing: a median time between
/// samples above 80 % of its limit (an app polling too many PIDs gets there).
pub fn apply_limits(trace: &mut Trace, map: &ColumnMap) {
    let mut check = SparseCheck::new(trace, map);
    for ch in Channel::ALL {
        check.feed(ch, trace.series(ch));
    }
    check.report(trace);
}

/// The sparse-sampling check of [`apply_limits`] made as samples arrive, so that a trace read
/// and replayed piece by piece ([`crate::replay::incremental`]) gives the same warnings without
/// keeping its samples: per channel the samples seen, the intervals above 80 % of the limit,
/// and those intervals themselves (only they can be the median the warning prints).
#[derive(Debug, Clone)]
pub struct SparseCheck {
    threshold_s: [f64; CHANNEL_COUNT],
    limit_s: [f64; CHANNEL_COUNT],
    samples: [usize; CHANNEL_COUNT],
    last_s: [f64; CHANNEL_COUNT],
    above: [Vec<f64>; CHANNEL_COUNT],
}

impl SparseCheck {
    /// Gives `trace` the map's staleness limits and starts the check with them.
    pub fn new(trace: &mut Trace, map: &ColumnMap) -> Self {
        for (name, s) in &map.columns {
            if let (Some(ch), Some(l)) = (Channel::from_column(name), s.stale_after_s) {
                trace.stale_after_s[ch.index()] = Some(l);
            }
        }
        let limit_s = trace.stale_limits(crate::signals::default_stale_after_s());
        SparseCheck {
            threshold_s: limit_s.map(|l| 0.8 * l),
            limit_s,
            samples: [0; CHANNEL_COUNT],
            last_s: [f64::NAN; CHANNEL_COUNT],
            above: Default::default(),
        }
    }

    /// Takes the next samples of `ch`, in order.
    pub fn feed(&mut self, ch: Channel, samples: &[(f64, f64)]) {
        let i = ch.index();
        let threshold = self.threshold_s[i];
        let mut last = self.last_s[i];
        for &(t, _) in samples {
            // The first sample has no interval (NaN compares false).
            if t - last > threshold {
                self.above[i].push(t - last);
            }
            last = t;
        }
        self.last_s[i] = last;
        self.samples[i] += samples.len();
    }

    /// Warns for each channel whose median interval is above its threshold.
    pub fn report(mut self, trace: &mut Trace) {
        for ch in Channel::ALL {
            let i = ch.index();
            if self.samples[i] < 10 {
                continue;
            }
            // The median interval (the element a sort would put at n/2 of the n intervals)
            // exceeds the threshold exactly when at least n − n/2 intervals do; the intervals
            // at or below it come first in that order, so the median is the
            // (n/2 − (n − above))-th of those above. (A channel's times increase, so every
            // interval is a positive number and the order is the usual one.)
            let n = self.samples[i] - 1;
            let mid = n / 2;
            let above = &mut self.above[i];
            if above.len() >= n - mid {
                let k = mid - (n - above.len());
                let median = *above.select_nth_unstable_by(k, f64::total_cmp).1;
                let origin = trace.origin.clone();
                trace.warn(format!(
                    "{origin}: {} is sampled every {median:.1} s (median), close to or beyond its {} s staleness limit, so it will often read as missing: log fewer PIDs in the app, or set columns.{}.stale_after_s in the column map",
                    ch.column(),
                    self.limit_s[i],
                    ch.column()
                ));
            }
        }
    }
}

/// Drops a fuel rate derived from the MAF where `vehicle` burns lean (compression ignition:
/// its air-fuel ratio runs from about 18 at full load to 70 at idle, so MAF over the
/// stoichiometric ratio would be two to four times its fuel), with a warning naming the file.
pub fn drop_maf_fuel_for_lean_burn(trace: &mut Trace, vehicle: &crate::model::Vehicle) {
    if !maf_fuel_burns_lean(trace, vehicle) {
        return;
    }
    trace.retain_samples(Channel::FuelRate, |_, _| false);
    warn_maf_fuel_dropped(trace, vehicle);
}

/// Whether [`drop_maf_fuel_for_lean_burn`] drops `trace`'s fuel rate: it is derived from the
/// MAF and `vehicle` burns lean.
pub fn maf_fuel_burns_lean(trace: &Trace, vehicle: &crate::model::Vehicle) -> bool {
    trace.fuel_from_maf.is_some()
        && vehicle.engine.kind == crate::model::params::EngineKind::Compression
}

/// What [`drop_maf_fuel_for_lean_burn`] says once the fuel rate is dropped.
pub fn warn_maf_fuel_dropped(trace: &mut Trace, vehicle: &crate::model::Vehicle) {
    trace.fuel_from_maf = None;
    let origin = trace.origin.clone();
    trace.warn(format!(
        "{origin}: the fuel rate is not derived from the MAF: {} is a compression-ignition engine, which runs lean (air-fuel ratio 18 to 70), so MAF over a stoichiometric ratio is not its fuel; the log has no measured fuel rate",
        vehicle.name
    ));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::column_map::MafFuel;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 20_000, .. ProptestConfig::default() })]

        /// The shortcut gives what the general parser gives, to the bit.
        #[test]
        fn plain_decimals_parse_to_the_same_bits(
            text in "[-+]?[0-9]{0,12}[.,]?[0-9]{0,12}[.,e]?[0-9]{0,3}",
            comma in any::<bool>(),
            x in any::<f64>(),
        ) {
            let bits = |v: Option<f64>| v.map(f64::to_bits);
            prop_assert_eq!(bits(parse_number(&text, comma)), bits(parse_number_general(&text, comma)), "{}", text);
            for t in [x.to_string(), format!("{x:.6}"), format!("{:.3}", x / 1e300)] {
                prop_assert_eq!(bits(parse_number(&t, comma)), bits(parse_number_general(&t, comma)), "{}", t);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 2_000, .. ProptestConfig::default() })]

        /// The sparse-sampling warning's count ("at least n − n/2 intervals above the
        /// threshold") says what the median it replaced said, on random positive intervals
        /// with many ties at the threshold.
        #[test]
        fn the_interval_count_is_the_median_test(
            dts in proptest::collection::vec(prop_oneof![Just(2.4), Just(0.1), 0.01f64..6.0], 9..60),
        ) {
            let threshold = 0.8 * 3.0;
            let mut sorted = dts.clone();
            let mid = sorted.len() / 2;
            let median = *sorted.select_nth_unstable_by(mid, f64::total_cmp).1;
            let above = dts.iter().filter(|&&d| d > threshold).count();
            prop_assert_eq!(above >= dts.len() - mid, median > threshold);
        }
    }

    fn map() -> ColumnMap {
        builtin_long_map()
    }

    fn read(text: &str) -> Trace {
        let m = map();
        read_long(
            text.as_bytes(),
            "t.csv",
            &m,
            m.long.as_ref().unwrap(),
            sniff_delimiter(text.as_bytes()),
            0.745,
        )
        .unwrap()
    }

    #[test]
    fn clock_times_parse() {
        let (t, dated) = parse_clock("15-Dec-2026 10:01:02.500").unwrap();
        assert!(dated);
        assert_eq!(days_from_civil(1970, 1, 1), 0);
        assert_eq!(days_from_civil(2000, 3, 1), 11_017);
        let d = days_from_civil(2026, 12, 15) as f64 * 86_400.0;
        assert!((t - d - 36_062.5).abs() < 1e-6, "{t}");
        assert_eq!(
            parse_clock("2026-12-15T10:01:02.5").unwrap().0,
            parse_clock("15-Dec-2026 10:01:02,5").unwrap().0
        );
        assert_eq!(parse_clock("10:00:00"), Some((36_000.0, false)));
        assert!(parse_clock("25:00:00").is_none());
        assert!(parse_clock("hello").is_none());
        let mut r = TimeReader::new(Some("clock"), 1.0, 0.0, false);
        assert_eq!(r.read("23:59:59"), Some(86_399.0));
        assert_eq!(r.read("00:00:01"), Some(86_401.0), "past midnight");
    }

    #[test]
    fn headers_with_their_unit_are_found() {
        let hs = ["Device Time", "Speed (OBD)(mph)", "Engine RPM(rpm)"];
        assert_eq!(
            find_header(hs, "Speed (OBD)"),
            Some((1, Some("mph".to_string())))
        );
        assert_eq!(find_header(hs, "Engine RPM(rpm)"), Some((2, None)));
        assert_eq!(find_header(hs, "Speed"), None, "not a unit after `Speed`");
    }

    #[test]
    fn long_rows_feed_their_channels_with_the_rows_units() {
        let text = "\"SECONDS\";\"PID\";\"VALUE\";\"UNITS\";\n\
            \"100,0\";\"Vehicle speed\";\"36\";\"km/h\";\n\
            \"100,5\";\"Engine coolant temperature\";\"194\";\"℉\";\n\
            \"101,0\";\"Vehicle speed\";\"22,5\";\"mph\";\n\
            \"101,2\";\"Fuel level\";\"40\";\"%\";\n\
            \"101,4\";\"Engine fuel rate\";\"3,6\";\"L/h\";\n\
            \"101,6\";\"Vehicle speed\";\"x\";\"km/h\";\n";
        let t = read(text);
        assert_eq!(t.rows, 6);
        let v = t.series(Channel::Speed);
        assert_eq!(v.len(), 2, "{:?}", t.warnings);
        assert_eq!(v[0], (100.0, 36.0));
        assert!((v[1].1 - 22.5 * 1.609_344).abs() < 1e-9);
        assert!((t.series(Channel::Coolant)[0].1 - 90.0).abs() < 1e-9);
        assert!((t.series(Channel::FuelRate)[0].1 - 0.745).abs() < 1e-9);
        assert!(
            t.warnings
                .iter()
                .any(|w| w.contains("`Fuel level` (1 samples from line 5)")),
            "{:?}",
            t.warnings
        );
        assert!(
            t.warnings.iter().any(|w| w.contains("line 7")),
            "{:?}",
            t.warnings
        );
    }

    #[test]
    fn maf_becomes_fuel_only_where_no_fuel_rate_is_logged() {
        let mut m = map();
        m.fuel_from_maf = Some(MafFuel {
            header: "Mass air flow rate".into(),
            unit: None,
            air_fuel_ratio: 14.7,
        });
        let layout = m.long.clone().unwrap();
        let only_maf = "SECONDS;PID;VALUE;UNITS\n0;Vehicle speed;0;km/h\n1;Mass air flow rate;14,7;g/s\n2;Vehicle speed;0;km/h\n";
        let t = read_long(only_maf.as_bytes(), "m.csv", &m, &layout, b';', 0.745).unwrap();
        assert_eq!(t.series(Channel::FuelRate), &[(1.0, 1.0)]);
        assert!(
            t.fuel_from_maf.as_ref().unwrap().contains("MAF / 14.7"),
            "{:?}",
            t.fuel_from_maf
        );
        let both = format!("{only_maf}3;Engine fuel rate;3,6;L/h\n");
        let t = read_long(both.as_bytes(), "m.csv", &m, &layout, b';', 0.745).unwrap();
        assert!(t.fuel_from_maf.is_none());
        assert_eq!(t.series(Channel::FuelRate).len(), 1);
        assert!((t.series(Channel::FuelRate)[0].1 - 0.745).abs() < 1e-9);
    }

    #[test]
    fn long_headers_are_recognised() {
        assert!(looks_long(
            b"\"SECONDS\";\"PID\";\"VALUE\";\"UNITS\";\n1;2;3;4"
        ));
        assert!(looks_long(b"\xef\xbb\xbfSECONDS,PID,VALUE,UNITS\n"));
        assert!(!looks_long(b"time_s,speed_kph\n"));
        assert_eq!(sniff_delimiter(b"a;b;c\n"), b';');
        assert_eq!(sniff_delimiter(b"a,b;c,d\n"), b',');
    }
}
