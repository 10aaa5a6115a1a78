//! A trace: timed samples of each input channel from one source, and the resampler that turns
//! it into estimator inputs on the 10 Hz grid.
//!
//! Samples arrive at any rate. On each tick a continuous channel is interpolated between the
//! samples around it, a discrete one (gear, A/C clutch) is held; a channel whose latest sample
//! is older than its staleness limit counts as missing, and the model supplies it. Every tick
//! also reports the age of each channel's latest sample.

use crate::estimator::Inputs;
use crate::signals::channel::{Channel, CHANNEL_COUNT};

/// Warnings kept in full per trace; the rest are counted.
pub const MAX_WARNINGS: usize = 50;

/// Timed samples of every channel, in canonical units.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Where the samples came from (file name), for messages.
    pub origin: String,
    /// Rows (or frames) read.
    pub rows: usize,
    /// The first warnings in full.
    pub warnings: Vec<String>,
    /// How many warnings there were in all.
    pub warning_count: usize,
    /// Unix time of the trace's time 0 (s), where the source knows it (a candump log's stamps).
    pub start_unix_s: Option<f64>,
    /// Things the reader did that the user must know but that are not problems (a layout
    /// recognised, a fuel rate derived from the MAF), printed as notes.
    pub notes: Vec<String>,
    /// Where the fuel rate is derived from the mass air flow (an estimate, see
    /// [`crate::signals::long_format::MafFuel`]) and not measured, the message that says so,
    /// shown as a warning whatever the verbosity (but not counted as a problem of the file).
    pub fuel_from_maf: Option<String>,
    /// Staleness limits (s) the source gives for some inputs (a column map's
    /// `stale_after_s`), in place of the replay's.
    pub stale_after_s: [Option<f64>; CHANNEL_COUNT],
    series: [Vec<(f64, f64)>; CHANNEL_COUNT],
}

impl Trace {
    /// An empty trace from `origin`.
    pub fn new(origin: &str) -> Self {
        Trace {
            origin: origin.to_string(),
            ..Default::default()
        }
    }

    /// Appends a sample; samples of a channel must come in increasing time.
    #[inline]
    pub fn push(&mut self, ch: Channel, t: f64, value: f64) {
        let s = &mut self.series[ch.index()];
        if s.last().is_some_and(|&(t0, _)| t <= t0) {
            return;
        }
        s.push((t, value));
    }

    /// Makes room for `n` more samples of `ch`, so that a reader that knows about how many rows
    /// are coming fills each series without growing it again and again (each growth past the
    /// allocator's small sizes moved the series to new pages: about 1 ms of a 137,000-row
    /// replay).
    pub fn reserve(&mut self, ch: Channel, n: usize) {
        self.series[ch.index()].reserve(n);
    }

    /// Adds a sample read from a file if it lies in the channel's valid range; otherwise warns
    /// `{place}: {value} {column} lies outside {lo}..{hi}; {what} ignored` (the place naming
    /// the file, line and column or PID, made only for a warning) and drops it. Both CSV
    /// readers take their cells here.
    pub fn push_in_range(
        &mut self,
        ch: Channel,
        t: f64,
        value: f64,
        place: impl FnOnce() -> String,
        what: &str,
    ) {
        let (lo, hi) = ch.valid_range();
        if (lo..=hi).contains(&value) {
            self.push(ch, t, value);
        } else {
            self.warn(format!(
                "{}: {value} {} lies outside {lo}..{hi}; {what} ignored",
                place(),
                ch.column()
            ));
        }
    }

    /// Keeps the samples of `ch` for which `keep(time, value)` holds, in order.
    pub fn retain_samples(&mut self, ch: Channel, mut keep: impl FnMut(f64, f64) -> bool) {
        self.series[ch.index()].retain(|&(t, v)| keep(t, v));
    }

    /// [`Trace::retain_samples`] on the samples of `ch` from index `from` on; those before it
    /// are kept as they are.
    pub fn retain_samples_from(
        &mut self,
        ch: Channel,
        from: usize,
        mut keep: impl FnMut(f64, f64) -> bool,
    ) {
        let s = &mut self.series[ch.index()];
        let from = from.min(s.len());
        let mut kept = from;
        for r in from..s.len() {
            let (t, v) = s[r];
            if keep(t, v) {
                s[kept] = (t, v);
                kept += 1;
            }
        }
        s.truncate(kept);
    }

    /// How many samples each channel has now (where a reader's next samples will start).
    pub fn lens(&self) -> [usize; CHANNEL_COUNT] {
        std::array::from_fn(|i| self.series[i].len())
    }

    /// Records a warning (the first [`MAX_WARNINGS`] in full, all counted).
    pub fn warn(&mut self, msg: String) {
        self.warning_count += 1;
        if self.warnings.len() < MAX_WARNINGS {
            self.warnings.push(msg);
        }
    }

    /// Samples of one channel, (time s, value).
    pub fn series(&self, ch: Channel) -> &[(f64, f64)] {
        &self.series[ch.index()]
    }

    /// First and last sample time of the speed channel (s).
    pub fn span(&self) -> Option<(f64, f64)> {
        let s = self.series(Channel::Speed);
        Some((s.first()?.0, s.last()?.0))
    }

    /// The staleness limits for this trace: `base`, with the source's own where it gives one.
    pub fn stale_limits(&self, base: [f64; CHANNEL_COUNT]) -> [f64; CHANNEL_COUNT] {
        let mut out = base;
        for (o, own) in out.iter_mut().zip(self.stale_after_s) {
            if let Some(s) = own {
                *o = s;
            }
        }
        out
    }

    /// Resamples on a grid of step `dt` from the first to the last speed sample, with the
    /// staleness limits `stale_after_s` (the source's own where it gives them).
    pub fn ticks(&self, dt: f64, stale_after_s: [f64; CHANNEL_COUNT]) -> Ticks<'_> {
        let (t0, t1) = self.span().unwrap_or((0.0, -1.0));
        let mut r = Resampler::new(self, dt, stale_after_s, t0);
        r.t1 = t1;
        Ticks { trace: self, r }
    }
}
/// One tick of the resampled trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// Time of the tick (s, the source's clock).
    pub time_s: f64,
    pub inputs: Inputs,
    /// Age of each channel's latest sample at this tick (s); `None` if it never had one.
    pub ages_s: [Option<f64>; CHANNEL_COUNT],
}

/// Longest gap in the speed samples bridged by a straight line from the sample before to the
/// sample after (s); a longer gap reads as no speed (a stop). Thirty seconds covers the
/// drop-outs of an OBD-II app's Bluetooth link without spanning a stop the log did not see.
pub const MAX_SPEED_BRIDGE_S: f64 = 30.0;

/// Iterator over the ticks of a trace.
pub struct Ticks<'a> {
    trace: &'a Trace,
    r: Resampler,
}

/// The resampler's state, apart from the trace it reads: [`Ticks`] over a whole trace, or a
/// replay that reads a file piece by piece and drops the samples behind the resampler
/// ([`crate::replay::incremental`]), giving each tick only once every sample it depends on is read
/// ([`Resampler::horizon_s`]).
#[derive(Debug, Clone)]
pub struct Resampler {
    dt: f64,
    t0: f64,
    /// Time of the last tick (s): the last speed sample's; infinite while a file is still
    /// being read.
    t1: f64,
    k: u64,
    cursor: [usize; CHANNEL_COUNT],
    stale_after_s: [f64; CHANNEL_COUNT],
    /// The channels with samples, in [`Channel::ALL`]'s order (`active[..n_active]`): a
    /// channel without any has no value and no age on every tick, so a tick looks only at
    /// these (a 10 Hz speed trace has one or two of the fifteen).
    active: [Channel; CHANNEL_COUNT],
    n_active: usize,
    /// The inputs of the last tick, each channel's value converted ([`set_input`]): only the
    /// active channels' inputs change from tick to tick, so only theirs are converted again.
    inputs: Inputs,
}

impl Resampler {
    /// Resampling of `trace` from `t0` (s) on a grid of step `dt` with the staleness limits
    /// `stale_after_s` (the trace's own where it gives them), the last tick not yet known.
    pub fn new(trace: &Trace, dt: f64, stale_after_s: [f64; CHANNEL_COUNT], t0: f64) -> Self {
        let mut r = Resampler {
            dt,
            t0,
            t1: f64::INFINITY,
            k: 0,
            cursor: [0; CHANNEL_COUNT],
            stale_after_s: trace.stale_limits(stale_after_s),
            active: [Channel::Speed; CHANNEL_COUNT],
            n_active: 0,
            inputs: inputs_from_canonical(&[None; CHANNEL_COUNT]),
        };
        r.take_channels(trace);
        r
    }

    /// Adds the channels that have samples now and had none before (kept in
    /// [`Channel::ALL`]'s order).
    pub fn take_channels(&mut self, trace: &Trace) {
        let had = &self.active[..self.n_active];
        if Channel::ALL
            .iter()
            .all(|ch| had.contains(ch) || trace.series[ch.index()].is_empty())
        {
            return;
        }
        let mut active = [Channel::Speed; CHANNEL_COUNT];
        let mut n = 0;
        for ch in Channel::ALL {
            if had.contains(&ch) || !trace.series[ch.index()].is_empty() {
                active[n] = ch;
                n += 1;
            }
        }
        (self.active, self.n_active) = (active, n);
    }

    /// Time of the first tick (s): the first speed sample's.
    pub fn t0(&self) -> f64 {
        self.t0
    }

    /// The last tick is at `t1` (s): the trace is read to its end.
    pub fn end_at(&mut self, t1: f64) {
        self.t1 = t1;
    }

    /// The time before which a tick depends only on samples `trace` holds (s), the rows of
    /// its file read up to `read_to_s` (s): the earliest of the active channels' last
    /// samples. A tick at t with t + 10⁻⁹ below it has a sample after it in every channel
    /// (the one it interpolates towards, or the one that ends a hold), so no sample still to
    /// be read (all later than `read_to_s`) can change it. A channel other than speed whose
    /// last sample is more than its staleness limit before `read_to_s` bounds nothing before
    /// `read_to_s`: a tick up to there holds that sample or finds it stale, and a later one
    /// would be too far from it to be interpolated towards (a column that stops while the
    /// file goes on no longer holds the other channels' samples in memory). Speed's last
    /// sample always bounds it: the ticks end at the last speed sample.
    pub fn horizon_s(&self, trace: &Trace, read_to_s: f64) -> f64 {
        self.active[..self.n_active]
            .iter()
            .map(|&ch| {
                let i = ch.index();
                let last = trace.series[i].last().map_or(f64::NEG_INFINITY, |s| s.0);
                if ch != Channel::Speed && read_to_s - last > self.stale_after_s[i] {
                    read_to_s
                } else {
                    last
                }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Time of the next tick (s).
    pub fn next_s(&self) -> f64 {
        self.t0 + self.k as f64 * self.dt
    }

    /// Drops the samples no later tick reads (those before each channel's cursor).
    pub fn drop_behind(&mut self, trace: &mut Trace) {
        for &ch in &self.active[..self.n_active] {
            let i = ch.index();
            trace.series[i].drain(..self.cursor[i]);
            self.cursor[i] = 0;
        }
    }

    /// The tick's inputs after [`Resampler::advance`].
    #[inline]
    pub fn inputs(&self) -> &Inputs {
        &self.inputs
    }
}

impl Iterator for Ticks<'_> {
    type Item = Tick;

    fn next(&mut self) -> Option<Tick> {
        let mut ages_s = [None; CHANNEL_COUNT];
        let (time_s, inputs) = self.next_into(&mut ages_s)?;
        Some(Tick {
            time_s,
            inputs,
            ages_s,
        })
    }
}

impl Ticks<'_> {
    /// The next tick as [`Iterator::next`] gives it, with the ages written into `ages_s`
    /// instead of into a new [`Tick`]: the replay loop keeps one record and has the tick's ages
    /// put straight into it, where a `Tick` would be built and copied (a tick is about 500
    /// bytes). The slot of every channel the trace has samples of is written (`None` before
    /// its first sample); the slots of the others are left as they are, so `ages_s` starts
    /// as all `None` and is given back tick after tick (it then reads as [`Tick::ages_s`]).
    /// The time (s) and inputs are returned; `None` after the last tick, `ages_s` then
    /// untouched.
    #[inline]
    pub fn next_into(
        &mut self,
        ages_s: &mut [Option<f64>; CHANNEL_COUNT],
    ) -> Option<(f64, Inputs)> {
        let t = self.advance(ages_s)?;
        Some((t, self.r.inputs))
    }

    /// The tick's inputs after [`Ticks::advance`].
    #[inline]
    pub fn inputs(&self) -> &Inputs {
        &self.r.inputs
    }

    /// [`Ticks::next_into`] without copying the inputs out: the next tick's time (s), its
    /// inputs then read in place with [`Ticks::inputs`] (the replay loop's way: a copy of the
    /// ~240 bytes of inputs every step was about 1 % of a whole replay).
    #[inline]
    pub fn advance(&mut self, ages_s: &mut [Option<f64>; CHANNEL_COUNT]) -> Option<f64> {
        self.r.advance(self.trace, ages_s)
    }
}

impl Resampler {
    /// The next tick of `trace` (see [`Ticks::advance`]): its time (s), its inputs then in
    /// [`Resampler::inputs`]; `None` past the last.
    #[inline]
    pub fn advance(
        &mut self,
        trace: &Trace,
        ages_s: &mut [Option<f64>; CHANNEL_COUNT],
    ) -> Option<f64> {
        self.advance_each(trace, |inputs, ch, value, age_s| {
            ages_s[ch.index()] = age_s;
            set_input(inputs, ch, value);
        })
    }

    /// The next tick of `trace` as its active channels' samples ([`Resampler::active`]'s
    /// order), appended to `out`: its time (s); `None` past the last. `set_input` of each
    /// gives [`Resampler::advance`]'s inputs (the reading thread of a replay on two threads
    /// hands these over: 72 bytes a tick of two channels, against 456 for the inputs and ages).
    #[inline]
    pub fn advance_samples(&mut self, trace: &Trace, out: &mut Vec<ChannelSample>) -> Option<f64> {
        self.advance_each(trace, |_, _, value, age_s| {
            out.push(ChannelSample { value, age_s });
        })
    }

    /// The channels a tick reads, in [`Channel::ALL`]'s order (only those with samples; more
    /// may join as a file is read, [`Resampler::take_channels`]).
    pub fn active(&self) -> &[Channel] {
        &self.active[..self.n_active]
    }

    /// The next tick: each active channel's value (`None`: none) and age (`None`: no sample
    /// yet) handed to `put` with the inputs; its time (s), `None` past the last.
    #[inline(always)]
    fn advance_each(
        &mut self,
        trace: &Trace,
        mut put: impl FnMut(&mut Inputs, Channel, Option<f64>, Option<f64>),
    ) -> Option<f64> {
        let t = self.t0 + self.k as f64 * self.dt;
        if t > self.t1 + 1e-9 {
            return None;
        }
        self.k += 1;
        let inputs = &mut self.inputs;
        for &ch in &self.active[..self.n_active] {
            let i = ch.index();
            let s = &trace.series[i];
            // Advance the cursor to the last sample at or before t (with a little slack for
            // floating-point grid times).
            let c = &mut self.cursor[i];
            while *c + 1 < s.len() && s[*c + 1].0 <= t + 1e-9 {
                *c += 1;
            }
            let Some(&(ta, va)) = s.get(*c) else {
                put(inputs, ch, None, None);
                continue;
            };
            if ta > t + 1e-9 {
                put(inputs, ch, None, None);
                continue;
            }
            let age = (t - ta).max(0.0);
            if age > self.stale_after_s[i] {
                // A gap in the speed (a logger's link drop-out) is bridged, not read as a stop:
                // speed is the one input the model cannot supply, and a zero would make the car
                // stop dead and leap back to speed when the samples return. Its age still says
                // it is stale.
                let bridged = match (ch, s.get(*c + 1)) {
                    (Channel::Speed, Some(&(tb, vb))) if tb - ta <= MAX_SPEED_BRIDGE_S => {
                        Some(interpolate(t, ta, va, tb, vb))
                    }
                    _ => None,
                };
                put(inputs, ch, bridged, Some(age));
                continue;
            }
            let v = match s.get(*c + 1) {
                Some(&(tb, vb))
                    if !ch.is_discrete() && tb > ta && tb - ta <= self.stale_after_s[i] =>
                {
                    interpolate(t, ta, va, tb, vb)
                }
                _ => va,
            };
            put(inputs, ch, Some(v), Some(age));
        }
        Some(t)
    }
}

/// One channel at one tick, as [`Resampler::advance_samples`] gives it: its value in the
/// channel's canonical unit (`None`: no value) and its sample's age (s; `None`: no sample).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelSample {
    pub value: Option<f64>,
    pub age_s: Option<f64>,
}

/// The straight line through (ta, va) and (tb, vb) at t: va + (vb − va)·(t − ta)/(tb − ta),
/// tb > ta. Between two equal samples (a stop, a flat road: most of the grade channel and a
/// fifth of a city trip's speed) the numerator is a zero and the quotient that same zero
/// (the divisor is positive), so it is left undivided: the same bits without a division.
#[inline(always)]
fn interpolate(t: f64, ta: f64, va: f64, tb: f64, vb: f64) -> f64 {
    let rise = (vb - va) * (t - ta);
    if vb == va {
        va + rise
    } else {
        va + rise / (tb - ta)
    }
}

/// The estimator's inputs from values in the canonical units of the channels (km/h, %, kPa,
/// % grade, 0/1): the one conversion both the offline resampler and the daemon's store use,
/// so live and replay feed the model the same numbers.
pub fn inputs_from_canonical(vals: &[Option<f64>; CHANNEL_COUNT]) -> Inputs {
    let mut x = Inputs::default();
    for ch in Channel::ALL {
        set_input(&mut x, ch, vals[ch.index()]);
    }
    x
}

/// Sets the input of channel `ch` from its value `v` in the channel's canonical unit (`None`:
/// none, which for speed is a standstill); [`inputs_from_canonical`] channel by channel, so
/// that the resampler updates only the channels a trace has.
#[inline]
pub(crate) fn set_input(x: &mut Inputs, ch: Channel, v: Option<f64>) {
    match ch {
        Channel::Speed => x.speed_mps = scaled(v.unwrap_or(0.0).max(0.0), 3.6),
        Channel::EngineRpm => x.engine_rpm = v,
        Channel::Pedal => x.pedal_pct = v,
        Channel::Gear => x.gear = v.map(|g| g.round().clamp(0.0, 12.0) as u8),
        Channel::EngineTorque => x.engine_torque_nm = v,
        Channel::Coolant => x.coolant_c = v,
        Channel::Oil => x.oil_c = v,
        Channel::TransOil => x.trans_oil_c = v,
        Channel::Catalyst => x.catalyst_c = v,
        Channel::Ambient => x.ambient_c = v,
        Channel::Baro => x.baro_pa = v.map(|k| k * 1000.0),
        Channel::Elevation => x.elevation_m = v,
        Channel::Grade => x.grade = v.map(|g| scaled(g, 100.0)),
        Channel::AcOn => x.ac_on = v.map(|a| a >= 0.5),
        Channel::FuelRate => x.fuel_gps = v,
    }
}

/// v / k for k > 0, a zero (either sign) left as it is, which is what the quotient is: a
/// standstill or a flat road costs no division.
#[inline(always)]
fn scaled(v: f64, k: f64) -> f64 {
    if v == 0.0 {
        v
    } else {
        v / k
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::channel::default_stale_after_s;

    #[test]
    fn interpolates_holds_and_goes_stale() {
        let mut t = Trace::new("x");
        t.push(Channel::Speed, 0.0, 0.0);
        t.push(Channel::Speed, 1.0, 36.0);
        t.push(Channel::Speed, 12.0, 36.0);
        t.push(Channel::Gear, 0.0, 1.0);
        t.push(Channel::Gear, 1.0, 2.0);
        t.push(Channel::Coolant, 0.0, 50.0);
        let ticks: Vec<_> = t.ticks(0.1, default_stale_after_s()).collect();
        assert_eq!(ticks.len(), 121);
        assert!((ticks[5].inputs.speed_mps - 5.0).abs() < 1e-9);
        assert_eq!(ticks[5].inputs.gear, Some(1));
        assert_eq!(ticks[10].inputs.gear, Some(2));
        assert_eq!(ticks[50].inputs.coolant_c, Some(50.0));
        assert_eq!(
            ticks[100].inputs.coolant_c,
            Some(50.0),
            "10 s old is still fresh"
        );
        assert!(ticks[120].inputs.coolant_c.is_none(), "stale after 10 s");
        assert!((ticks[120].ages_s[Channel::Coolant.index()].unwrap() - 12.0).abs() < 1e-6);
        assert!(ticks[0].ages_s[Channel::Oil.index()].is_none());
    }

    /// The resampler's shortcuts past a division give the bits of the division.
    #[test]
    fn the_division_free_cases_give_the_divided_bits() {
        // Zeros of both signs, equal and unequal samples, t before and after ta.
        let vals = [0.0, -0.0, 1.5, -2.25, 36.0, 1e-300];
        let times = [
            (0.0, 0.1, 0.1),
            (0.0, 0.1, -1e-10),
            (5.0, 7.5, 6.0),
            (1.0, 1.5, 1.0),
        ];
        for &va in &vals {
            for &vb in &vals {
                for &(ta, tb, t) in &times {
                    let divided = va + (vb - va) * (t - ta) / (tb - ta);
                    let got = interpolate(t, ta, va, tb, vb);
                    assert_eq!(got.to_bits(), divided.to_bits(), "{va} {vb} {ta} {tb} {t}");
                }
            }
            for k in [3.6, 100.0] {
                assert_eq!(scaled(va, k).to_bits(), (va / k).to_bits());
            }
        }
    }

    /// `next_into` handed the same ages tick after tick (as the replay loop does) gives every
    /// tick the iterator gives, though it writes only the active channels' slots: channels
    /// that start late, go stale, come back and are held, and a speed gap that is bridged.
    #[test]
    fn next_into_on_one_record_is_the_iterator() {
        let mut t = Trace::new("x");
        for i in 0..200 {
            let ts = i as f64 * 0.5;
            if !(60..70).contains(&i) {
                t.push(Channel::Speed, ts, (i % 37) as f64);
            }
            if i > 20 && !(100..150).contains(&i) {
                t.push(Channel::Coolant, ts, 20.0 + 0.3 * i as f64);
            }
            if i % 9 == 0 {
                t.push(Channel::Gear, ts, (i % 6) as f64);
            }
        }
        t.push(Channel::Grade, 40.0, 2.0);
        let want: Vec<Tick> = t.ticks(0.1, default_stale_after_s()).collect();
        let mut ticks = t.ticks(0.1, default_stale_after_s());
        let mut ages_s = [None; CHANNEL_COUNT];
        let mut got = Vec::new();
        while let Some((time_s, inputs)) = ticks.next_into(&mut ages_s) {
            got.push(Tick {
                time_s,
                inputs,
                ages_s,
            });
        }
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert_eq!(g, w);
        }
        assert!(want
            .iter()
            .any(|w| w.inputs.coolant_c.is_none() && w.time_s > 60.0));
    }
}
