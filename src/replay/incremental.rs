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
//! read, as they were; a tick is made only once every channel it reads has a sample after it,
//! or (a channel other than speed) has none within its staleness limit before the last row
//! read ([`crate::signals::trace::Resampler::horizon_s`]), so the samples still to come
//! cannot change it.
//!
//! The replay is two halves (`halves.rs`), the reading (rows, filters, resampler) and
//! the stepping (estimator, summary, sink), so that the reading can run on a thread of its
//! own (`pipeline.rs`) where a core is free, handing over the same ticks.

use std::path::Path;

pub use super::halves::Streamed;
use super::halves::{Reader, Stepper};
use super::{csv_failure, ReplayOptions};
use crate::model::Vehicle;
use crate::signals::csv_input::{open_csv_file, CsvOpen, WideCsv};
use crate::signals::{ColumnMap, Trace};
use crate::stream::StreamRecord;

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
    /// the reading runs on a thread of its own beside the stepping (`pipeline.rs`): the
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
        let IncrementalCsv { rows, trace, map } = self;
        let mut stepper = Stepper::new(&trace.origin, vehicle, opts, stream_fields, sink);
        let mut reader = Reader::new(rows, trace, map, vehicle, opts);
        if two_threads {
            reader = super::pipeline::read_beside(reader, chunk_rows, &mut stepper);
        } else {
            while reader.piece(chunk_rows, &mut stepper) {}
        }
        reader.finish(vehicle, stepper.summary)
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
