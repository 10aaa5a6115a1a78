//! The two halves of a CSV file replayed as it is read ([`super::incremental`]): the reading
//! ([`Reader`]: rows, the sparse-sampling check, the lean-burn rule, the plausibility
//! bounds, the resampler) and the stepping ([`Stepper`]: the estimator, the summary, the
//! sink), joined by [`TickOut`].
//!
//! Why apart: on one thread the stepping half takes each tick straight from the resampler;
//! on two ([`super::pipeline`]) the reading half runs on a thread of its own and hands its
//! ticks over in batches. Both ways the stepping half gets the same ticks in the same order.

use super::{csv_failure, ReplayOptions, STEP_S};
use crate::estimator::{Estimator, Inputs};
use crate::exit;
use crate::model::Vehicle;
use crate::signals::csv_input::WideCsv;
use crate::signals::long_format::{maf_fuel_burns_lean, warn_maf_fuel_dropped, SparseCheck};
use crate::signals::plausible::{Plausible, Tally};
use crate::signals::trace::{inputs_from_canonical, set_input, ChannelSample, Resampler};
use crate::signals::{Channel, ColumnMap, Trace, CHANNEL_COUNT};
use crate::stream::StreamRecord;
use crate::summary::Summary;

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

/// Where the reading half hands its ticks: the stepping half itself ([`Stepper`]), or a
/// batch for the stepping thread ([`super::pipeline`]).
pub(super) trait TickOut {
    /// Takes the next tick of `trace` from `r`; false past the last.
    fn tick(&mut self, r: &mut Resampler, trace: &Trace) -> bool;
}

/// The reading half of a streamed replay: the rows, the filters and the resampler.
pub(super) struct Reader<'m> {
    /// The file's rows after its header.
    rows: Box<WideCsv<'m, std::fs::File>>,
    /// The samples read and not yet behind the resampler, with the file's notes and warnings.
    trace: Trace,
    /// A fuel rate from the MAF is dropped (a lean-burn engine).
    lean: bool,
    /// The sparse-sampling warning, kept from the intervals as they are read.
    sparse: SparseCheck,
    /// The plausibility bounds, and the samples they dropped (said once the file is read).
    plausible: Plausible,
    tally: Tally,
    /// The ticks, from the first speed sample on (`None` before it).
    resampler: Option<Resampler>,
    /// Some speed sample was read (a file without one is an error at its end).
    any_speed: bool,
    /// The samples span more than a trace may (an error at the end; no tick is made).
    too_long: bool,
    /// Staleness limits of the channels (s), the replay's own.
    stale_after_s: [f64; CHANNEL_COUNT],
    /// The most samples held at once after a piece was ticked (all channels).
    peak_held: usize,
}

impl<'m> Reader<'m> {
    /// The reading half of replaying `rows` (the trace so far in `trace`, read through
    /// `map`) for `vehicle`.
    pub(super) fn new(
        rows: Box<WideCsv<'m, std::fs::File>>,
        mut trace: Trace,
        map: &ColumnMap,
        vehicle: &Vehicle,
        opts: &ReplayOptions,
    ) -> Self {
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
    pub(super) fn finish(
        self,
        vehicle: &Vehicle,
        mut summary: Summary,
    ) -> anyhow::Result<Streamed> {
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
    /// The trip's estimator, fresh at its start.
    est: Estimator,
    /// The inputs of the last tick handed over from another thread (only the active
    /// channels' change from tick to tick, as in the [`Resampler`]).
    inputs: Inputs,
    /// The one record every step is written into (no estimate is built and copied).
    rec: StreamRecord,
    /// The trip's summary, closed once the file is read.
    pub(super) summary: Summary,
    /// Where each record goes (the trip's row, its kept records, its stream file).
    sink: F,
}

impl<F: FnMut(&StreamRecord)> Stepper<F> {
    /// A fresh estimator for `vehicle` and a summary of the trip read from `origin`.
    pub(super) fn new(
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
