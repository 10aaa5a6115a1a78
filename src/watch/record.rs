//! One estimate as `watch` sees it: the reading side of the estimate stream.
//!
//! The record is [`StreamJson`], the one type the daemon writes and the replay source converts
//! to; a [`Sample`] is that record plus what only the daemon sends beside it (stuck inputs,
//! fault counters), so the socket and the replay source feed the screen one model, and a
//! field added to the stream is read here without a second definition to keep in step. Reading
//! tolerates what a live link throws at it: unknown extra fields (the format allows them), an
//! effect or input it does not know, a `null` where serde_json wrote a non-finite number.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::stream::{StreamJson, StreamRecord};

/// One estimate of the stream (the record, field for field, in the units of its names) with
/// the daemon's extras.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Sample {
    /// The stream record.
    #[serde(flatten)]
    pub record: StreamJson,
    /// Inputs the daemon found stuck (a frozen value), by name; empty from a file.
    #[serde(default)]
    pub stuck_inputs: Vec<String>,
    /// The daemon's fault counters, when the stream comes from `fueltwin run`.
    #[serde(default)]
    pub health: Option<DaemonFaults>,
}

impl std::ops::Deref for Sample {
    type Target = StreamJson;
    fn deref(&self) -> &StreamJson {
        &self.record
    }
}

impl std::ops::DerefMut for Sample {
    fn deref_mut(&mut self) -> &mut StreamJson {
        &mut self.record
    }
}

/// The daemon's `health` field, reduced to what the screen shows: every fault counter summed
/// over the buses, the buses that are down, and the step timing. Unknown fields are ignored and
/// missing ones count zero, so an older or newer daemon still shows what it sends.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(default)]
pub struct DaemonFaults {
    /// Per bus, by bus name.
    pub buses: BTreeMap<String, BusFaults>,
    /// Steps that came late.
    pub overruns: u64,
    /// Longest interval between two steps since start (ms).
    pub step_interval_max_ms: f64,
    /// System-clock steps.
    pub clock_jumps: u64,
    /// Inputs that went stuck.
    pub stuck_events: u64,
    /// Slow readers dropped.
    pub readers_dropped: u64,
    /// CSV write errors.
    pub csv_errors: u64,
}

/// One bus's fault counters as the daemon sends them.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(default)]
pub struct BusFaults {
    /// Interface.
    pub interface: String,
    /// Open and reading.
    pub up: bool,
    /// Error frames.
    pub error_frames: u64,
    /// Bus-off reports.
    pub bus_off: u64,
    /// Frames not matching the DBC.
    pub decode_errors: u64,
    /// Identifiers not in the DBC.
    pub unknown_ids: u64,
    /// Values out of range or invalid.
    pub rejected_values: u64,
    /// Reopenings after failures.
    pub reconnects: u64,
    /// Frames lost in fueltwin's receive queue (it read too slowly).
    pub rx_dropped: u64,
}

impl DaemonFaults {
    /// Sum of a per-bus counter.
    pub fn total(&self, f: impl Fn(&BusFaults) -> u64) -> u64 {
        self.buses.values().map(f).sum()
    }

    /// Interfaces that are down now.
    pub fn down(&self) -> Vec<&str> {
        self.buses
            .values()
            .filter(|b| !b.up)
            .map(|b| b.interface.as_str())
            .collect()
    }
}

/// Longest part of a bad line quoted back in a message.
const QUOTE_CHARS: usize = 60;
/// Longest part of the JSON parser's own message kept: serde_json quotes a mistyped string
/// value whole, and a message must fit the status line whatever the line held.
const REASON_CHARS: usize = 80;

/// `text` cut to `max` characters, with `…` where it was cut.
fn clip(text: &str, max: usize) -> String {
    let mut out: String = text.chars().take(max).collect();
    if text.chars().count() > max {
        out.push('…');
    }
    out
}

impl Sample {
    /// Parses one JSON line of the stream. Errors are short messages for the status line, never
    /// panics: the caller counts the line and goes on.
    pub fn parse_line(line: &str) -> Result<Sample, String> {
        let s: Sample = serde_json::from_str(line).map_err(|e| {
            // serde_json ends its message with the position; keep that whole and cut the
            // reason before it.
            let full = e.to_string();
            let at = format!(" at line {} column {}", e.line(), e.column());
            let reason = full.strip_suffix(&at).unwrap_or(&full);
            format!(
                "{}{at} in `{}`",
                clip(reason, REASON_CHARS),
                clip(line, QUOTE_CHARS)
            )
        })?;
        if !s.time_s.is_finite() {
            return Err("time_s is not a finite number".into());
        }
        Ok(s)
    }

    /// The sample of a replayed record: the record in its published form, as the daemon's
    /// JSON carries it.
    pub fn from_record(r: &StreamRecord) -> Sample {
        Sample::from(&r.to_json())
    }
}

impl From<&StreamJson> for Sample {
    /// What `parse_line` of the serialised object gives.
    fn from(j: &StreamJson) -> Sample {
        Sample {
            record: j.clone(),
            stuck_inputs: Vec::new(),
            health: None,
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::Effect;
    use crate::signals::Channel;

    /// A complete object as the stream writes it, with known values.
    pub(crate) fn known_json() -> StreamJson {
        crate::stream::tests::known()
    }

    #[test]
    fn parsing_the_serialised_object_gives_the_direct_conversion() {
        let j = known_json();
        let line = serde_json::to_string(&j).unwrap();
        let parsed = Sample::parse_line(&line).unwrap();
        assert_eq!(parsed, Sample::from(&j));
        assert_eq!(parsed.effect_fuel_gps[Effect::Wind.index()], 0.06);
        assert_eq!(parsed.age_s[Channel::FuelRate.index()], None);
        assert_eq!(parsed.age_s[Channel::Speed.index()], Some(0.1));
    }

    #[test]
    fn extra_fields_and_unknown_names_are_ignored_nulls_tolerated() {
        let mut v: serde_json::Value = serde_json::to_value(known_json()).unwrap();
        v["something_new"] = serde_json::json!([1, 2]);
        v["effect_fuel_gps"]["flux_capacitor"] = serde_json::json!(9.0);
        v["age_s"]["warp"] = serde_json::json!(1.0);
        v["engine_rpm_model"] = serde_json::Value::Null;
        let s = Sample::parse_line(&v.to_string()).unwrap();
        assert!(s.engine_rpm_model.is_nan());
        assert!((s.effect_fuel_gps.iter().sum::<f64>() - 0.28).abs() < 1e-12);
    }

    #[test]
    fn malformed_lines_are_errors_not_panics() {
        let good = serde_json::to_value(known_json()).unwrap();
        let mut no_time = good.clone();
        no_time.as_object_mut().unwrap().remove("time_s");
        let mut null_time = good.clone();
        null_time["time_s"] = serde_json::Value::Null;
        let mut bad_gear = good.clone();
        bad_gear["gear_model"] = serde_json::json!(-1);
        for line in [
            String::new(),
            "{".into(),
            "not json at all".into(),
            "[1,2,3]".into(),
            "{\"time_s\": 1}".into(),
            no_time.to_string(),
            null_time.to_string(),
            bad_gear.to_string(),
            "x".repeat(500),
            // serde_json quotes a mistyped string whole (found by tests/fuzz.rs).
            format!("{{\"time_s\": \"{}\"}}", "y".repeat(5000)),
        ] {
            let e = Sample::parse_line(&line).unwrap_err();
            assert!(e.chars().count() < 200, "message stays short: {e}");
            assert!(
                e.contains(" at line ") || e.starts_with("time_s"),
                "message says where: {e}"
            );
        }
    }
}
