//! Replay of a wide CSV file as it is read: a few thousand rows at a time go through the same
//! filters as a whole trace (the sparse-sampling check, the lean-burn MAF rule, the
//! plausibility bounds), the resampler ticks as far as the samples read decide, and the
//! samples behind it are dropped.
//!
//! Why: the whole trace of a long trip was held in memory only to be read once in order. Its
//! pages (4.4 MB for a 10 Hz trace of speed and grade over 3.8 h, about 1,100 page faults and
//! their release) were about a tenth of a whole replay's CPU time, and a fleet's multi-GB
//! file needed that much memory per trip in flight. Every record, warning, summary and error
//! is what [`super::load_trace_with`] and [`super::replay_trace_with`] give for the same
//! file, in the same order (tested against them): the warnings are said once the file is
//! read, as they were; a tick is made only once every channel it reads has a sample after it
//! ([`Resampler::horizon_s`]), so the samples still to come cannot change it.
//!
//! The replay is two halves, the reading ([`Reader`]: rows, filters, resampler) and the
//! stepping ([`Stepper`]: estimator, summary, sink), so that the reading can run on a thread
//! of its own ([`super::pipeline`]) where a core is free, handing over the same ticks.

use std::path::Path;

use super::{csv_failure, ReplayOptions, STEP_S};
use crate::estimator::{Estimator, Inputs};
use crate::exit;
use crate::model::Vehicle;
use crate::signals::csv_input::{open_csv_file, CsvOpen, WideCsv};
use crate::signals::long_format::{maf_fuel_burns_lean, warn_maf_fuel_dropped, SparseCheck};
use crate::signals::plausible::{Plausible, Tally};
use crate::signals::trace::{inputs_from_canonical, set_input, ChannelSample, Resampler};
use crate::signals::{Channel, ColumnMap, Trace, CHANNEL_COUNT};
use crate::stream::StreamRecord;
use crate::summary::Summary;

/// Rows read between two runs of the resampler: a window of a few hundred kB that stays in
/// the cache.
const CHUNK_ROWS: usize = 4096;

/// A CSV file opened for replay.
pub enum Opened<'m> {
    /// A wide file, to be replayed as it is read ([`IncrementalCsv::run`]).
    Stream(IncrementalCsv<'m>),
    /// A file read whole (a long-format OBD export), as [`super::load_trace_with`] gives it.
    Whole(Trace),
}

/// A wide CSV file with its header read.
pub struct IncrementalCsv<'m> {
    rows: Box<WideCsv<'m, std::fs::File>>,
    trace: Trace,
    map: &'m ColumnMap,
}

/// What a streamed replay gives: the summary (its input warnings counted) and the trace as it
/// ends (its notes and warnings, its last samples; `span` the first and last speed sample's
/// times, which the dropped samples no longer show).
pub struct Streamed {
    pub summary: Summary,
    pub trace: Trace,
    pub span: Option<(f64, f64)>,
    /// The most samples (all channels) held at once between two pieces: what the replay's
    /// memory grows with, bounded by the piece's rows unless speed stops while the file goes on.
    pub peak_samples_held: usize,
}

/// Opens the CSV file at `path` through `map` for `vehicle`: a header error is an error here,
/// with the exit status [`super::load_trace_with`] gives it.
pub fn open<'m>(path: &Path, map: &'m ColumnMap, vehicle: &Vehicle) -> anyhow::Result<Opened<'m>> {
    let density = vehicle.fuel.density_kg_per_l;
    // Room for a piece and the samples the resampler still holds from the one before.
    match open_csv_file(path, map, density, 2 * CHUNK_ROWS).map_err(csv_failure)? {
        CsvOpen::Whole(t) => Ok(Opened::Whole(super::settle_csv(t, vehicle)?)),
        CsvOpen::Rows(rows, trace) => Ok(Opened::Stream(IncrementalCsv { rows, trace, map })),
    }
}

impl IncrementalCsv<'_> {
    /// Reads and replays the file with a fresh estimator, `sink` seeing every record, as
    /// [`super::replay_trace_with`] over [`super::load_trace_with`]'s trace would; the file's
    /// errors (no rows, no speed, a span too long) come once it is read. With `two_threads`
    /// the reading runs on a thread of its own beside the stepping ([`super::pipeline`]): the
    /// same records, summary, warnings and errors, sooner where a core is free.
    pub fn run(
        self,
        vehicle: &Vehicle,
        opts: &ReplayOptions,
        stream_fields: bool,
        two_threads: bool,
        sink: impl FnMut(&StreamRecord),
    ) -> anyhow::Result<Streamed> {
        self.run_in_pieces(vehicle, opts, stream_fields, CHUNK_ROWS, two_threads, sink)
    }

    /// [`IncrementalCsv::run`] reading `chunk_rows` rows at a time (the tests cut files into
    /// pieces of one row and up).
    fn run_in_pieces(
        self,
        vehicle: &Vehicle,
        opts: &ReplayOptions,
        stream_fields: bool,
        chunk_rows: usize,
        two_threads: bool,
        sink: impl FnMut(&StreamRecord),
    ) -> anyhow::Result<Streamed> {
        let mut reader = Reader::new(self, vehicle, opts);
        let mut stepper = Stepper::new(&reader.trace.origin, vehicle, opts, stream_fields, sink);
        if two_threads {
            reader = super::pipeline::read_beside(reader, chunk_rows, &mut stepper);
        } else {
            while reader.piece(chunk_rows, &mut stepper) {}
        }
        reader.finish(vehicle, stepper.summary)
    }
}

/// Where the reading half hands its ticks: the stepping half itself ([`Stepper`]), or a
/// batch for the stepping thread ([`super::pipeline`]).
pub(super) trait TickOut {
    /// Takes the next tick of `trace` from `r`; false past the last.
    fn tick(&mut self, r: &mut Resampler, trace: &Trace) -> bool;
}

/// The reading half of a streamed replay: the rows, the filters and the resampler.
pub(super) struct Reader<'m> {
    rows: Box<WideCsv<'m, std::fs::File>>,
    trace: Trace,
    /// A fuel rate from the MAF is dropped (a lean-burn engine).
    lean: bool,
    sparse: SparseCheck,
    plausible: Plausible,
    tally: Tally,
    resampler: Option<Resampler>,
    any_speed: bool,
    too_long: bool,
    stale_after_s: [f64; CHANNEL_COUNT],
    /// The most samples held at once after a piece was ticked (all channels).
    peak_held: usize,
}

impl<'m> Reader<'m> {
    /// The reading half of replaying `csv` for `vehicle`.
    fn new(csv: IncrementalCsv<'m>, vehicle: &Vehicle, opts: &ReplayOptions) -> Self {
        let IncrementalCsv {
            rows,
            mut trace,
            map,
        } = csv;
        let lean = maf_fuel_burns_lean(&trace, vehicle);
        let sparse = SparseCheck::new(&mut trace, map);
        Reader {
            rows,
            trace,
            lean,
            sparse,
            plausible: Plausible::for_vehicle(vehicle),
            tally: Tally::default(),
            resampler: None,
            any_speed: false,
            too_long: false,
            stale_after_s: opts.stale_after_s,
            peak_held: 0,
        }
    }

    /// Reads up to `chunk_rows` rows and hands `out` every tick they decide; false once the
    /// file is read (every tick then handed).
    pub(super) fn piece(&mut self, chunk_rows: usize, out: &mut impl TickOut) -> bool {
        let trace = &mut self.trace;
        let from = trace.lens();
        let more = self.rows.read_rows(trace, chunk_rows);
        // The filters in the order the whole trace meets them: the sparse-sampling check on
        // what was read, the lean-burn rule, the plausibility bounds.
        for ch in Channel::ALL {
            let new = &trace.series(ch)[from[ch.index()]..];
            self.any_speed |= ch == Channel::Speed && !new.is_empty();
            self.sparse.feed(ch, new);
        }
        if self.lean {
            let i = Channel::FuelRate.index();
            trace.retain_samples_from(Channel::FuelRate, from[i], |_, _| false);
        }
        self.plausible.retain_from(trace, from, &mut self.tally);
        if self.resampler.is_none() {
            if let Some(&(t0, _)) = trace.series(Channel::Speed).first() {
                self.resampler = Some(Resampler::new(trace, STEP_S, self.stale_after_s, t0));
            }
        }
        if let Some(r) = self.resampler.as_mut() {
            r.take_channels(trace);
            let last = trace.series(Channel::Speed).last().map_or(r.t0(), |s| s.0);
            // A span the whole trace would refuse is refused once the file is read; no tick
            // is made over it meanwhile.
            self.too_long |= crate::limits::check_span("", r.t0(), last).is_err();
            if !more {
                r.end_at(last);
            }
            if !self.too_long {
                tick(r, trace, more, self.rows.last_time_s(), out);
                r.drop_behind(trace);
                let held = Channel::ALL.iter().map(|&ch| trace.series(ch).len()).sum();
                self.peak_held = self.peak_held.max(held);
            }
        }
        more
    }

    /// The checks and warnings once the file is read, and `summary` closed: the replay's
    /// result, or the file's error.
    fn finish(self, vehicle: &Vehicle, mut summary: Summary) -> anyhow::Result<Streamed> {
        let Reader {
            rows,
            mut trace,
            lean,
            sparse,
            plausible,
            tally,
            resampler,
            any_speed,
            peak_held,
            ..
        } = self;
        rows.finish(&trace, any_speed).map_err(csv_failure)?;
        sparse.report(&mut trace);
        if lean {
            warn_maf_fuel_dropped(&mut trace, vehicle);
        }
        tally.report(&plausible, &mut trace);
        let span = resampler.as_ref().map(|r| {
            let last = trace.series(Channel::Speed).last().map_or(r.t0(), |s| s.0);
            (r.t0(), last)
        });
        if let Some((a, b)) = span {
            crate::limits::check_span(&trace.origin, a, b).map_err(exit::data)?;
        }
        summary.input_warnings = trace.warning_count;
        summary.close();
        Ok(Streamed {
            summary,
            trace,
            span,
            peak_samples_held: peak_held,
        })
    }
}

/// Makes the ticks the samples read decide, the rows read up to `read_to_s` (all of them
/// once the file is read, `more` false), each handed to `out`.
fn tick(r: &mut Resampler, trace: &Trace, more: bool, read_to_s: f64, out: &mut impl TickOut) {
    // Every tick before the horizon is decided by the samples read; once the file is read,
    // every tick is.
    let horizon_s = if more {
        r.horizon_s(trace, read_to_s)
    } else {
        f64::INFINITY
    };
    while r.next_s() + 1e-9 < horizon_s {
        if !out.tick(r, trace) {
            return;
        }
    }
}

/// The stepping half of a streamed replay: each tick stepped into the one record,
/// summarised and handed to the sink, as [`super::replay_trace_with`] does.
pub(super) struct Stepper<F> {
    est: Estimator,
    /// The inputs of the last tick handed over from another thread (only the active
    /// channels' change from tick to tick, as in the [`Resampler`]).
    inputs: Inputs,
    rec: StreamRecord,
    summary: Summary,
    sink: F,
}

impl<F: FnMut(&StreamRecord)> Stepper<F> {
    /// A fresh estimator for `vehicle` and a summary of the trip read from `origin`.
    fn new(
        origin: &str,
        vehicle: &Vehicle,
        opts: &ReplayOptions,
        stream_fields: bool,
        sink: F,
    ) -> Self {
        let mut est = Estimator::new(vehicle, opts.config);
        est.set_stream_fields(stream_fields);
        Stepper {
            est,
            inputs: inputs_from_canonical(&[None; CHANNEL_COUNT]),
            rec: StreamRecord {
                time_s: 0.0,
                unix_time_s: None,
                estimate: Default::default(),
                ages_s: [None; CHANNEL_COUNT],
            },
            summary: Summary::start(origin, vehicle, 0),
            sink,
        }
    }

    /// Steps the ticks at `times_s` (s) handed over from another thread
    /// ([`super::pipeline`]) as `samples` of `channels` ([`Resampler::advance_samples`]).
    pub(super) fn take(
        &mut self,
        channels: &[Channel],
        times_s: &[f64],
        samples: &[ChannelSample],
    ) {
        let n = channels.len();
        let Stepper {
            est,
            inputs,
            rec,
            summary,
            sink,
        } = self;
        for (k, &time_s) in times_s.iter().enumerate() {
            for (&ch, s) in channels.iter().zip(&samples[k * n..(k + 1) * n]) {
                rec.ages_s[ch.index()] = s.age_s;
                set_input(inputs, ch, s.value);
            }
            step(est, rec, summary, sink, time_s, inputs);
        }
    }
}

/// Steps the tick at `time_s` (s) with `inputs` (its ages already in `rec`) into `rec`,
/// summarised and handed to `sink`.
#[inline(always)]
fn step(
    est: &mut Estimator,
    rec: &mut StreamRecord,
    summary: &mut Summary,
    sink: &mut impl FnMut(&StreamRecord),
    time_s: f64,
    inputs: &Inputs,
) {
    rec.time_s = time_s;
    est.step_into(inputs, STEP_S, &mut rec.estimate);
    summary.record(rec.time_s, &rec.estimate, STEP_S);
    sink(rec);
}

impl<F: FnMut(&StreamRecord)> TickOut for Stepper<F> {
    #[inline]
    fn tick(&mut self, r: &mut Resampler, trace: &Trace) -> bool {
        let Some(time_s) = r.advance(trace, &mut self.rec.ages_s) else {
            return false;
        };
        let s = self;
        step(
            &mut s.est,
            &mut s.rec,
            &mut s.summary,
            &mut s.sink,
            time_s,
            r.inputs(),
        );
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::{load_trace_with, replay_trace_with};

    /// A small generator of test files (xorshift), so that the test needs no crate.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }
        fn unit(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// A CSV trip with what the filters and the resampler meet: a sparse coolant with gaps
    /// past its staleness limit, empty cells, a speed with drop-outs (bridged and not) and
    /// implausible jumps, a fuel rate with values above the engine's, times that go back,
    /// rows the one-pass reader leaves to the general path (quotes, letters, exponents), an
    /// unknown column, a MAF column.
    fn messy_csv(seed: u64, rows: usize, maf: bool) -> String {
        let mut r = Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1);
        let mut out = String::from(if maf {
            "time_s,speed_kph,coolant_c,maf_gps,grade_pct,odd\n"
        } else {
            "time_s,speed_kph,coolant_c,fuel_rate_gps,grade_pct,odd\n"
        });
        let (mut t, mut v) = (r.unit() * 3.0, 0.0f64);
        for i in 0..rows {
            t += match r.below(50) {
                0 => 12.0 + r.unit() * 30.0,
                1 => -0.5,
                _ => 0.1,
            };
            v = (v + (r.unit() - 0.5) * 6.0).clamp(0.0, 130.0);
            let speed = match r.below(60) {
                0 => String::new(),
                1 => format!("{:.3}", v + 90.0),
                2 => "\"12.5\"".to_string(),
                _ => format!("{v:.4}"),
            };
            // Some files log the coolant too sparsely for its 10 s limit (every 9 s).
            let every = if seed % 4 == 1 { 90 } else { 10 };
            let coolant = if i % every == 0 && r.below(5) != 0 {
                format!("{:.1}", 20.0 + i as f64 * 0.05)
            } else {
                String::new()
            };
            let fuel = match r.below(40) {
                0 => "400".to_string(),
                1 => "x".to_string(),
                2 => "1e-1".to_string(),
                3 => String::new(),
                _ => format!("{:.5}", 0.2 + v * 0.02 + r.unit() * 0.1),
            };
            let grade = if r.below(3) == 0 {
                "-0.000000".to_string()
            } else {
                format!("{:.2}", (r.unit() - 0.5) * 4.0)
            };
            out.push_str(&format!("{t:.3},{speed},{coolant},{fuel},{grade},z\n"));
        }
        out
    }

    /// Everything a replay gives, as text (NaN and −0 told apart): records, summary, the
    /// trace's messages and counts, and the span; or the error.
    fn whole(path: &Path, map: &ColumnMap, v: &Vehicle, opts: &ReplayOptions) -> String {
        let trace = match load_trace_with(path, map, v, None) {
            Ok(t) => t,
            Err(e) => return format!("error {e:#}"),
        };
        let mut recs = Vec::new();
        let s = replay_trace_with(&trace, v, opts, true, |r| recs.push(format!("{r:?}")));
        let span = trace.span();
        format!(
            "{recs:?}\n{s:?}\n{:?} {} {} {:?} {span:?}",
            trace.warnings, trace.warning_count, trace.rows, trace.notes
        )
    }

    fn in_pieces(
        path: &Path,
        map: &ColumnMap,
        v: &Vehicle,
        opts: &ReplayOptions,
        n: usize,
        two: bool,
    ) -> String {
        let csv = match open(path, map, v) {
            Ok(Opened::Stream(c)) => c,
            Ok(Opened::Whole(_)) => return "whole".into(),
            Err(e) => return format!("error {e:#}"),
        };
        let mut recs = Vec::new();
        match csv.run_in_pieces(v, opts, true, n, two, |r| recs.push(format!("{r:?}"))) {
            Ok(d) => {
                let t = &d.trace;
                format!(
                    "{recs:?}\n{:?}\n{:?} {} {} {:?} {:?}",
                    d.summary, t.warnings, t.warning_count, t.rows, t.notes, d.span
                )
            }
            Err(e) => format!("error {e:#}"),
        }
    }

    /// Read in pieces of 1, 2, 3, 7, 64 and 4,096 rows, a file gives what the whole trace
    /// gives, bit for bit: every record, the summary, every warning in its order, the rows
    /// and the span; under a spark and a compression-ignition engine (whose MAF fuel is
    /// dropped), with and without the MAF column. Also an empty body, a file without a valid
    /// speed, and a span too long.
    #[test]
    fn a_file_read_in_pieces_replays_as_the_whole_trace() {
        let dir = std::env::temp_dir().join(format!("fueltwin-incr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let spark = crate::config::catalogue::vehicle(None).unwrap();
        let mut diesel = spark.clone();
        diesel.engine.kind = crate::model::params::EngineKind::Compression;
        diesel.engine.manifold_bar_per_imep = 0.0;
        let opts = ReplayOptions::default();
        let mut maf_map = ColumnMap::canonical();
        maf_map.fuel_from_maf = Some(crate::signals::column_map::MafFuel {
            header: "maf_gps".into(),
            unit: Some("g/s".into()),
            air_fuel_ratio: 14.7,
        });
        let mut files: Vec<(String, ColumnMap)> = Vec::new();
        for seed in 0..12u64 {
            let maf = seed % 3 == 0;
            let rows = [40, 300, 1500][seed as usize % 3];
            let map = if maf {
                maf_map.clone()
            } else {
                ColumnMap::canonical()
            };
            files.push((messy_csv(seed, rows, maf), map));
        }
        // A clean file whose coolant is logged every 9 s (a warning the messy files push past
        // the fifty kept in full).
        let mut sparse = String::from("time_s,speed_kph,coolant_c\n");
        for i in 0..2000 {
            let coolant = if i % 90 == 0 {
                format!("{}", 20 + i / 90)
            } else {
                String::new()
            };
            sparse.push_str(&format!(
                "{:.1},{:.2},{coolant}\n",
                i as f64 * 0.1,
                (i % 400) as f64 * 0.2
            ));
        }
        files.push((sparse, ColumnMap::canonical()));
        // Columns that stop while the file goes on: the coolant and the fuel rate pause
        // past their staleness limits and resume, the coolant once more within its limit;
        // the A/C flag (discrete) stops for good.
        files.push((stopping_columns(3000), ColumnMap::canonical()));
        files.push(("time_s,speed_kph\n".into(), ColumnMap::canonical()));
        files.push((
            "time_s,speed_kph\n0,900\n1,950\n".into(),
            ColumnMap::canonical(),
        ));
        files.push((
            "time_s,speed_kph\n0,10\n1e9,12\n".into(),
            ColumnMap::canonical(),
        ));
        let mut seen = String::new();
        for (k, (text, map)) in files.iter().enumerate() {
            let path = dir.join(format!("t{k}.csv"));
            std::fs::write(&path, text).unwrap();
            for v in [&spark, &diesel] {
                let want = whole(&path, map, v, &opts);
                seen.push_str(&want);
                for n in [1, 2, 3, 7, 64, 4096] {
                    for two in [false, true] {
                        let got = in_pieces(&path, map, v, &opts, n, two);
                        assert!(
                            got == want,
                            "file {k} in pieces of {n} (two threads: {two}) under {:?}:\n{}",
                            v.engine.kind,
                            first_difference(&want, &got)
                        );
                    }
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
        // The files meet every filter and error (so that the comparison covers them).
        for what in [
            "implausible value",
            "does not increase",
            "is not a number",
            "is sampled every",
            "not derived from the MAF",
            "no data rows",
            "the times run from",
        ] {
            assert!(seen.contains(what), "no file gave `{what}`");
        }
    }

    /// A 10 Hz trip of `rows` rows whose coolant, fuel-rate and A/C columns stop after 100
    /// rows; the coolant resumes at row 1,500 (after 140 s), pauses 5 s (within its 10 s
    /// limit) at row 2,000 and stops again at 2,200, the fuel rate resumes at row 2,500.
    fn stopping_columns(rows: usize) -> String {
        let mut out = String::from("time_s,speed_kph,grade_pct,coolant_c,fuel_rate_gps,ac_on\n");
        for i in 0..rows {
            let on = |a: usize, b: usize| (a..b).contains(&i);
            let coolant = if on(0, 100) || on(1500, 2000) || on(2050, 2200) {
                format!("{:.1}", 20.0 + i as f64 * 0.02)
            } else {
                String::new()
            };
            let fuel = if on(0, 100) || i >= 2500 {
                format!("{:.3}", 0.3 + (i % 50) as f64 * 0.01)
            } else {
                String::new()
            };
            let ac = if i < 100 { "1" } else { "" };
            out.push_str(&format!(
                "{:.1},{:.2},{:.2},{coolant},{fuel},{ac}\n",
                i as f64 * 0.1,
                30.0 + (i % 300) as f64 * 0.1,
                ((i % 70) as f64 - 35.0) * 0.05
            ));
        }
        out
    }

    /// A column that stops while the file goes on holds no samples back: 30,000 rows in
    /// pieces of 64 keep at most a few pieces' samples (before, every sample after the stop
    /// was held to the end), on one thread and on two.
    #[test]
    fn a_column_that_stops_does_not_hold_the_file() {
        let dir = std::env::temp_dir().join(format!("fueltwin-stop-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("stops.csv");
        std::fs::write(&path, stopping_columns(30_000)).unwrap();
        let v = crate::config::catalogue::vehicle(None).unwrap();
        let map = ColumnMap::canonical();
        for two in [false, true] {
            let Ok(Opened::Stream(csv)) = open(&path, &map, &v) else {
                panic!("not streamed")
            };
            let d = csv
                .run_in_pieces(&v, &ReplayOptions::default(), false, 64, two, |_| {})
                .unwrap();
            assert!(
                d.peak_samples_held < 1_000,
                "{} samples held at once (two threads: {two})",
                d.peak_samples_held
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn first_difference(a: &str, b: &str) -> String {
        let i = a.bytes().zip(b.bytes()).take_while(|(x, y)| x == y).count();
        let from = i.saturating_sub(200);
        format!(
            "whole:  ...{}\npieces: ...{}",
            &a[from..(i + 200).min(a.len())],
            &b[from..(i + 200).min(b.len())]
        )
    }
}
