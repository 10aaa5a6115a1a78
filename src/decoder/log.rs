//! The offline log reader: a candump log through the compiled map into a [`Trace`], with the
//! same decoder ([`BusDecoder`]) and the same source-priority and stuck rules as the daemon's
//! latest-value store, so a log replayed offline gives what the daemon saw live.

use std::io::BufRead;
use std::path::Path;
use std::sync::Arc;

use crate::can::frame::{CanFrame, LogRecord};
use crate::can::{CandumpReader, FrameProblem, InterfaceId};
use crate::decoder::bus::{BusDecoder, FrameOutcome};
use crate::decoder::map::CanMap;
use crate::signals::channel::{Channel, CHANNEL_COUNT};
use crate::signals::sample::{Sample, MAX_SOURCES};
use crate::signals::stuck::StuckClock;
use crate::signals::trace::Trace;

/// Turns prioritised samples into a [`Trace`]: a sample is kept unless a source listed before
/// it had a fresh value at that time (the same rule the daemon's store applies at each tick).
pub struct TraceBuilder {
    /// The trace being built.
    pub trace: Trace,
    last_t: [[f64; MAX_SOURCES]; CHANNEL_COUNT],
    stale_after_s: [f64; CHANNEL_COUNT],
    /// The stuck rule ([`StuckClock`], shared with the daemon's store), and which sources are
    /// stuck now (to count each episode once).
    stuck_clock: StuckClock,
    stuck: [[bool; MAX_SOURCES]; CHANNEL_COUNT],
    /// Times a source went stuck.
    pub stuck_events: u64,
}

impl TraceBuilder {
    /// An empty trace from `origin`, with the map's staleness limits and no stuck check.
    pub fn new(origin: &str, stale_after_s: [f64; CHANNEL_COUNT]) -> Self {
        TraceBuilder {
            trace: Trace::new(origin),
            last_t: [[f64::NEG_INFINITY; MAX_SOURCES]; CHANNEL_COUNT],
            stale_after_s,
            stuck_clock: StuckClock::new([0.0; CHANNEL_COUNT]),
            stuck: [[false; MAX_SOURCES]; CHANNEL_COUNT],
            stuck_events: 0,
        }
    }

    /// With the map's stuck limits (s; 0 = not checked): a non-zero value unchanged to the bit
    /// for longer than its limit while the vehicle moves is dropped, as the daemon drops it.
    pub fn with_stuck(mut self, stuck_after_s: [f64; CHANNEL_COUNT]) -> Self {
        self.stuck_clock = StuckClock::new(stuck_after_s);
        self
    }

    /// Adds one sample, if no better source is fresh (a stuck source is not fresh). Returns
    /// the input when this sample made its source stuck (for a warning naming the line).
    #[inline]
    pub fn push(&mut self, s: Sample) -> Option<Channel> {
        let i = s.channel.index();
        let p = usize::from(s.priority).min(MAX_SOURCES - 1);
        self.stuck_clock.note_standstill(&s);
        if self.stuck_clock.checks(s.channel) {
            self.stuck_clock.note_value(&s);
            let now_stuck = self.stuck_clock.is_stuck(s.channel, p, s.value, s.t_s);
            let went_stuck = now_stuck && !self.stuck[i][p];
            self.stuck_events += u64::from(went_stuck);
            self.stuck[i][p] = now_stuck;
            if now_stuck {
                return went_stuck.then_some(s.channel);
            }
        }
        let limit = s.t_s - self.stale_after_s[i];
        let lt = &mut self.last_t[i];
        let stuck = &self.stuck[i];
        let better_fresh = (0..p).any(|q| lt[q] >= limit && !stuck[q]);
        lt[p] = s.t_s;
        if !better_fresh {
            self.trace.push(s.channel, s.t_s, s.value);
        }
        None
    }
}

/// What reading a candump log found, beyond the trace.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LogStats {
    /// Frames read (good lines).
    pub frames: u64,
    /// Lines that could not be parsed.
    pub bad_lines: u64,
    /// Frames on interfaces that are not a configured bus.
    pub other_interface: u64,
    /// The names of those interfaces, in the order first seen.
    pub other_interfaces: Vec<String>,
    /// Frames whose identifier is not in the bus's DBC.
    pub unknown_ids: u64,
    /// Error frames.
    pub error_frames: u64,
    /// Frames with a length or multiplexor problem.
    pub frame_problems: u64,
    /// Values rejected (out of range, invalid).
    pub rejected_values: u64,
    /// Flow-meter totaliser resets and wraps.
    pub meter_resets: u64,
    /// See `meter_resets`.
    pub meter_wraps: u64,
    /// Lines whose time stamp is earlier than the line before.
    pub backwards: u64,
    /// Times an input's source went stuck (the daemon's rule: unchanged while moving).
    pub stuck_events: u64,
    /// Steps of the logger's clock (a gap or a step back of more than
    /// [`CLOCK_STEP_US`]): the time base is shifted so the trace runs on without the gap.
    pub clock_steps: u64,
    /// Time stamp of the first frame (µs since the Unix epoch, or the log's origin); trace
    /// times are seconds since it.
    pub start_us: Option<u64>,
    /// Time stamp of the last frame (µs).
    pub end_us: Option<u64>,
}

/// A jump of the log's time stamps larger than this (µs), forwards or backwards, is a step of
/// the logger's clock (NTP after boot, an RTC set late) rather than traffic: every message
/// of a powertrain bus repeats within a second, so ten seconds of silence with the log going
/// on is not a drive. The gap is removed (the trace goes on one frame gap later) and counted.
pub const CLOCK_STEP_US: u64 = 10_000_000;

/// Reads a candump log through `map` into a trace. Trace times are seconds since the log's
/// first frame (the log's own clock, never the wall clock); the absolute start is in
/// [`LogStats::start_us`]. Bad lines and frames are warnings naming the line; reading goes on.
pub fn read_candump<R: BufRead>(input: R, origin: &str, map: &Arc<CanMap>) -> (Trace, LogStats) {
    let mut reader = CandumpReader::new(input);
    let mut decoders: Vec<BusDecoder> = (0..map.buses.len())
        .map(|b| BusDecoder::new(Arc::clone(map), b))
        .collect();
    let mut builder = TraceBuilder::new(origin, map.stale_after_s).with_stuck(map.stuck_after_s);
    let mut stats = LogStats::default();
    // Interface id (as the reader interns them) → bus index, or None for other interfaces.
    let mut iface_bus: Vec<Option<Option<usize>>> = Vec::new();
    let mut last_us = 0u64;
    // Clock steps: the raw stamp of the line before, and the shift applied since the last step.
    let mut last_raw_us = 0u64;
    let mut shift_us: i128 = 0;
    let mut first_unknown: Option<String> = None;
    // One record, rewritten in place by each line (see `CandumpReader::read_record_into`).
    let mut slot = LogRecord {
        timestamp_us: 0,
        interface: InterfaceId(0),
        frame: CanFrame::empty(),
        direction: None,
    };
    while let Some(read) = reader.read_record_into(&mut slot) {
        let rec = &slot;
        match read {
            Ok(()) => {}
            Err(e) => {
                stats.bad_lines += 1;
                let stop = matches!(e.kind, crate::can::CandumpErrorKind::Io(_));
                builder.trace.warn(format!("{origin}: {e}"));
                if stop {
                    break;
                }
                continue;
            }
        };
        let line = reader.line_number();
        let InterfaceId(ii) = rec.interface;
        let ii = usize::from(ii);
        if iface_bus.len() <= ii {
            iface_bus.resize(ii + 1, None);
        }
        let bus = match iface_bus[ii] {
            Some(b) => b,
            None => {
                let name = reader.interface_name(rec.interface).unwrap_or("");
                let b = map.bus_for_interface(name);
                if b.is_none() {
                    stats.other_interfaces.push(name.to_string());
                    builder.trace.warn(format!(
                            "{origin}: line {line}: interface `{name}` is not a configured bus ({}); its frames are skipped (offline, `--bus NAME={name}` reads a bus from it)",
                            map.buses
                                .iter()
                                .map(|b| format!("{} = {}", b.interface, b.name))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    );
                }
                iface_bus[ii] = Some(b);
                b
            }
        };
        stats.frames += 1;
        builder.trace.rows += 1;
        let raw_us = rec.timestamp_us;
        if stats.start_us.is_some() && raw_us.abs_diff(last_raw_us) > CLOCK_STEP_US {
            stats.clock_steps += 1;
            let jump_s = (raw_us as f64 - last_raw_us as f64) / 1e6;
            if stats.clock_steps <= 3 {
                builder.trace.warn(format!("{origin}: line {line}: the time stamps jump by {jump_s:+.3} s; taken as a step of the logger's clock, the gap is removed"),
                );
            }
            // Map this stamp to 10 ms after the latest time reached.
            shift_us = i128::from(last_us) + 10_000 - i128::from(raw_us);
        }
        last_raw_us = raw_us;
        let shifted = i128::from(raw_us) + shift_us;
        let ts_us = u64::try_from(shifted.max(0)).unwrap_or(u64::MAX);
        let start = *stats.start_us.get_or_insert(ts_us);
        if ts_us < last_us {
            stats.backwards += 1;
            if stats.backwards <= 3 {
                builder.trace.warn(format!("{origin}: line {line}: time stamp goes backwards; samples older than the latest are dropped"),
                );
            }
        }
        last_us = last_us.max(ts_us);
        stats.end_us = Some(last_us);
        let Some(bus) = bus else {
            stats.other_interface += 1;
            continue;
        };
        let t = ts_us.saturating_sub(start) as f64 / 1e6;
        let dec = &mut decoders[bus];
        let mut went_stuck = None;
        let outcome = dec.on_frame(t, &rec.frame, |s| {
            if let Some(c) = builder.push(s) {
                went_stuck = Some(c);
            }
        });
        if let Some(c) = went_stuck {
            stats.stuck_events += 1;
            if stats.stuck_events <= 5 {
                let limit = map.stuck_after_s[c.index()];
                builder.trace.warn(format!("{origin}: line {line}: {} has not changed for {limit} s while moving: stuck, treated as missing until it changes", c.column()),
                );
            }
        }
        match outcome {
            FrameOutcome::Decoded {
                message,
                problem: Some(p),
                ..
            } => {
                stats.frame_problems += 1;
                let m = &map.buses[bus].dbc.messages()[message];
                let what = match p {
                    FrameProblem::Short { got, expected } => {
                        format!("{got} data bytes, the DBC says {expected}; signals past the data not decoded")
                    }
                    FrameProblem::Long { got, expected } => {
                        format!("{got} data bytes, the DBC says {expected}")
                    }
                    FrameProblem::UnknownMuxValue { value, .. } => {
                        format!("multiplexor value {value} selects no signal")
                    }
                };
                builder.trace.warn(format!(
                    "{origin}: line {line}: frame 0x{:X} ({}): {what}",
                    rec.frame.id(),
                    m.name
                ));
            }
            FrameOutcome::Decoded { .. } | FrameOutcome::Remote => {}
            FrameOutcome::UnknownId => {
                stats.unknown_ids += 1;
                if first_unknown.is_none() {
                    first_unknown = Some(format!(
                        "0x{:X} on {} at line {line}",
                        rec.frame.id(),
                        map.buses[bus].interface
                    ));
                }
            }
            FrameOutcome::ErrorFrame => stats.error_frames += 1,
        }
    }
    for d in &decoders {
        stats.rejected_values += d.counters.out_of_range + d.counters.invalid;
        stats.meter_resets += d.counters.meter_resets;
        stats.meter_wraps += d.counters.meter_wraps;
    }
    let mut trace = builder.trace;
    if stats.unknown_ids > 0 {
        trace.warn(format!(
            "{origin}: {} frames with identifiers not in their bus's DBC (first {})",
            stats.unknown_ids,
            first_unknown.unwrap_or_default()
        ));
    }
    if stats.error_frames > 0 {
        trace.warn(format!("{origin}: {} error frames", stats.error_frames));
    }
    if stats.meter_resets > 0 {
        trace.warn(format!(
            "{origin}: flow-meter totaliser reset {} times (differencing restarted)",
            stats.meter_resets
        ));
    }
    if trace.span().is_none() {
        trace.warn(format!(
            "{origin}: no vehicle speed in the log (sources: {})",
            map.sources[Channel::Speed.index()].join(", ")
        ));
    }
    (trace, stats)
}

/// Reads a candump log file through `map` (see [`read_candump`]).
pub fn read_candump_trace(path: &Path, map: &Arc<CanMap>) -> std::io::Result<(Trace, LogStats)> {
    let f = std::fs::File::open(path)?;
    Ok(read_candump(
        std::io::BufReader::with_capacity(1 << 16, f),
        &path.display().to_string(),
        map,
    ))
}
