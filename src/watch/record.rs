//! One estimate as `watch` sees it: the reading side of the estimate stream.
//!
//! [`crate::stream::StreamJson`] is the writing side (it borrows its map keys and only
//! serialises). The watcher needs an owned, parsable twin that tolerates what a live link
//! throws at it: unknown extra fields (the format allows them), an effect or input it does not
//! know, a `null` where serde_json wrote a non-finite number. Both the socket client and the
//! replay source produce a [`Sample`], so the screen is fed by one model whatever the source.

use std::collections::BTreeMap;

use serde::{Deserialize, Deserializer};

use crate::model::{Effect, EFFECT_COUNT};
use crate::signals::{Channel, CHANNEL_COUNT};
use crate::stream::{StreamJson, StreamRecord};

/// One estimate of the stream, in the units of the JSON field names.
///
/// Why not `StreamJson` itself: that type is tied to serialisation with `&'static str` keys;
/// this one is owned, indexed by [`Effect::index`] and [`Channel::index`] for the screen, and
/// carries the optional extra `fuel_predicted_matched_g` for an exact running error.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Sample {
    /// Step time on the source clock (s).
    pub time_s: f64,
    /// Vehicle speed (km/h).
    #[serde(deserialize_with = "nan_if_null")]
    pub speed_kph: f64,
    /// Measured fuel rate (g/s); absent without a flow meter.
    pub fuel_measured_gps: Option<f64>,
    /// Predicted fuel rate (g/s).
    #[serde(deserialize_with = "nan_if_null")]
    pub fuel_predicted_gps: f64,
    /// Measured − predicted (g/s).
    pub residual_gps: Option<f64>,
    /// Cumulative measured fuel (g), over the steps that had a measurement.
    #[serde(deserialize_with = "nan_if_null")]
    pub fuel_measured_g: f64,
    /// Cumulative predicted fuel (g), over every step.
    #[serde(deserialize_with = "nan_if_null")]
    pub fuel_predicted_g: f64,
    /// Cumulative predicted fuel over the steps that had a measurement (g): an extra field the
    /// replay source fills so the running error compares like with like; a daemon may send it.
    #[serde(default)]
    pub fuel_predicted_matched_g: Option<f64>,
    /// Trip fuel economy from measured fuel (mpg, US).
    pub mpg_measured: Option<f64>,
    /// Trip fuel economy from predicted fuel (mpg, US).
    pub mpg_predicted: Option<f64>,
    /// Modelled coolant temperature (°C).
    #[serde(deserialize_with = "nan_if_null")]
    pub coolant_model_c: f64,
    /// Measured coolant temperature (°C).
    pub coolant_measured_c: Option<f64>,
    /// Modelled engine oil temperature (°C).
    #[serde(deserialize_with = "nan_if_null")]
    pub oil_model_c: f64,
    /// Measured engine oil temperature (°C).
    pub oil_measured_c: Option<f64>,
    /// Modelled transmission oil temperature (°C).
    #[serde(deserialize_with = "nan_if_null")]
    pub trans_oil_model_c: f64,
    /// Measured transmission oil temperature (°C).
    pub trans_oil_measured_c: Option<f64>,
    /// Modelled catalyst temperature (°C).
    #[serde(deserialize_with = "nan_if_null")]
    pub catalyst_model_c: f64,
    /// Measured catalyst temperature (°C).
    pub catalyst_measured_c: Option<f64>,
    /// Gear of the model's shift schedule (0 neutral).
    pub gear_model: u8,
    /// Gear reported by the vehicle.
    pub gear_measured: Option<u8>,
    /// Modelled engine speed (rpm).
    #[serde(deserialize_with = "nan_if_null")]
    pub engine_rpm_model: f64,
    /// Measured engine speed (rpm).
    pub engine_rpm_measured: Option<f64>,
    /// Fuel each effect adds now (g/s), by [`Effect::index`]; an effect not sent counts zero.
    #[serde(default, deserialize_with = "effects_by_name")]
    pub effect_fuel_gps: [f64; EFFECT_COUNT],
    /// Predicted fuel rate with the unmeasured wind as tail wind (g/s).
    #[serde(deserialize_with = "nan_if_null")]
    pub wind_band_low_gps: f64,
    /// Predicted fuel rate with the unmeasured wind as head wind (g/s).
    #[serde(deserialize_with = "nan_if_null")]
    pub wind_band_high_gps: f64,
    /// Age of each input's latest sample (s), by [`Channel::index`]; `None` if never seen or
    /// not sent.
    #[serde(default, deserialize_with = "ages_by_name")]
    pub age_s: [Option<f64>; CHANNEL_COUNT],
    /// Inputs the daemon found stuck (a frozen value), by name; empty from a file.
    #[serde(default)]
    pub stuck_inputs: Vec<String>,
    /// The daemon's fault counters, when the stream comes from `fueltwin run`.
    #[serde(default)]
    pub health: Option<DaemonFaults>,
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

    /// The sample of a replayed record: the same conversion the daemon's JSON goes through,
    /// plus the matched predicted fuel that the JSON lacks.
    pub fn from_record(r: &StreamRecord) -> Sample {
        let mut s = Sample::from(&r.to_json());
        s.fuel_predicted_matched_g = Some(r.estimate.fuel_predicted_matched_g);
        s
    }
}

impl From<&StreamJson> for Sample {
    /// Field for field; what `parse_line` of the serialised object would give.
    fn from(j: &StreamJson) -> Sample {
        let mut effect_fuel_gps = [0.0; EFFECT_COUNT];
        for e in Effect::ALL {
            effect_fuel_gps[e.index()] = j.effect_fuel_gps.get(e.name()).copied().unwrap_or(0.0);
        }
        let mut age_s = [None; CHANNEL_COUNT];
        for c in Channel::ALL {
            age_s[c.index()] = j.age_s.get(c.short()).copied().flatten();
        }
        Sample {
            time_s: j.time_s,
            speed_kph: j.speed_kph,
            fuel_measured_gps: j.fuel_measured_gps,
            fuel_predicted_gps: j.fuel_predicted_gps,
            residual_gps: j.residual_gps,
            fuel_measured_g: j.fuel_measured_g,
            fuel_predicted_g: j.fuel_predicted_g,
            fuel_predicted_matched_g: Some(j.fuel_predicted_matched_g),
            mpg_measured: j.mpg_measured,
            mpg_predicted: j.mpg_predicted,
            coolant_model_c: j.coolant_model_c,
            coolant_measured_c: j.coolant_measured_c,
            oil_model_c: j.oil_model_c,
            oil_measured_c: j.oil_measured_c,
            trans_oil_model_c: j.trans_oil_model_c,
            trans_oil_measured_c: j.trans_oil_measured_c,
            catalyst_model_c: j.catalyst_model_c,
            catalyst_measured_c: j.catalyst_measured_c,
            gear_model: j.gear_model,
            gear_measured: j.gear_measured,
            engine_rpm_model: j.engine_rpm_model,
            engine_rpm_measured: j.engine_rpm_measured,
            effect_fuel_gps,
            wind_band_low_gps: j.wind_band_low_gps,
            wind_band_high_gps: j.wind_band_high_gps,
            age_s,
            stuck_inputs: Vec::new(),
            health: None,
        }
    }
}

/// serde_json writes NaN and infinities as `null`: read them back as NaN (shown as "—") rather
/// than rejecting the whole line.
fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn effects_by_name<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; EFFECT_COUNT], D::Error> {
    let m = Option::<BTreeMap<String, Option<f64>>>::deserialize(d)?.unwrap_or_default();
    let mut out = [0.0; EFFECT_COUNT];
    for (name, v) in m {
        if let (Ok(e), Some(v)) = (Effect::parse(&name), v) {
            out[e.index()] = v;
        }
    }
    Ok(out)
}

fn ages_by_name<'de, D: Deserializer<'de>>(d: D) -> Result<[Option<f64>; CHANNEL_COUNT], D::Error> {
    let m = Option::<BTreeMap<String, Option<f64>>>::deserialize(d)?.unwrap_or_default();
    let mut out = [None; CHANNEL_COUNT];
    for (name, v) in m {
        if let Some(c) = Channel::ALL.iter().find(|c| c.short() == name) {
            out[c.index()] = v.filter(|a| a.is_finite());
        }
    }
    Ok(out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A complete object as the stream writes it, with known values.
    pub(crate) fn known_json() -> StreamJson {
        StreamJson {
            time_s: 123.4,
            speed_kph: 48.25,
            fuel_measured_gps: Some(1.2345),
            fuel_predicted_gps: 1.2,
            residual_gps: Some(0.0345),
            fuel_measured_g: 432.1,
            fuel_predicted_matched_g: 420.0,
            fuel_predicted_g: 420.0,
            mpg_measured: Some(26.5),
            mpg_predicted: Some(27.25),
            coolant_model_c: 88.0,
            coolant_measured_c: Some(87.5),
            oil_model_c: 92.0,
            oil_measured_c: None,
            trans_oil_model_c: 71.0,
            trans_oil_measured_c: Some(70.0),
            catalyst_model_c: 455.0,
            catalyst_measured_c: Some(450.0),
            gear_model: 4,
            gear_measured: Some(5),
            engine_rpm_model: 1520.0,
            engine_rpm_measured: Some(1515.0),
            effect_fuel_gps: Effect::ALL
                .iter()
                .map(|e| (e.name(), 0.01 * (e.index() as f64 + 1.0)))
                .collect(),
            wind_band_low_gps: 1.15,
            wind_band_high_gps: 1.26,
            age_s: Channel::ALL
                .iter()
                .map(|c| (c.short(), (c.index() < 12).then_some(0.1)))
                .collect(),
        }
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
