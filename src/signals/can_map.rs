//! Which DBC signal feeds which model input: the `[[bus]]`, `[inputs.*]` and `[[flow_meter]]`
//! parts of `config/fueltwin.toml`, checked against the DBC files once, then applied to every
//! frame with a table lookup.
//!
//! ```toml
//! [[bus]]
//! name = "vehicle"
//! interface = "can0"
//! role = "vehicle"                      # the vehicle's own powertrain bus: never transmitted on
//! dbc = "dbc/ford-cgea-powertrain.dbc"
//!
//! [inputs.coolant_c]
//! stale_after_s = 5.0
//! sources = [                            # in priority order: the first fresh source wins
//!   { bus = "instrumentation", message = "TCM_Temperatures", signal = "TcCoolant_C",
//!     qualifier = { signal = "TcOpenCircuit", bit_clear = 1 } },
//!   { bus = "vehicle", signal = "EngClnt_Te_Actl" },   # message found by signal name
//! ]
//!
//! [inputs.fuel_rate_gps]
//! sources = [{ flow_meter = "ffm" }]
//!
//! [[flow_meter]]
//! name = "ffm"
//! bus = "instrumentation"
//! message = "FFM_FuelFlow"
//! rate = "FuelRate_mLps"
//! total = "FuelTotal_mL"
//! temperature = "FuelTemp_C"
//! status = "FfmStatus"
//! status_ok = [0, 1]
//! use = "rate"                           # or "total": differences of the totaliser
//! ```
//!
//! Units come from the DBC (`kph`, `degC`, `mbar`, `mL/s`, ...) and are converted to the
//! canonical ones of [`Channel`]; `unit = "..."` overrides a DBC's unit, and `scale`/`offset`
//! replace the conversion altogether (canonical = physical · scale + offset). Every reference
//! is checked when the map is built, and errors name the key (`inputs.coolant_c.sources[1]`),
//! the bus and the DBC file.
//!
//! Decoding ([`BusDecoder`]) allocates nothing per frame; the same decoder feeds the daemon's
//! latest-value store and the offline [`read_candump_trace`], so live and replay agree.

use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

use crate::can::frame::CanFrame;
use crate::can::{CandumpReader, Dbc, FrameProblem, InterfaceId, SignalValue};
use crate::model::params::Fuel;
use crate::signals::channel::{Channel, CHANNEL_COUNT};
use crate::signals::flow_meter::{FlowMeter, MeterParams, MeterReading, RateSource, TotalStep};
use crate::signals::plausible::Plausible;
pub use crate::signals::sample::{Sample, MAX_SOURCES};
use crate::signals::stuck::StuckClock;
use crate::signals::trace::{default_stale_after_s, Trace};
pub use crate::signals::units::unit_conversion;
use crate::signals::units::{norm_unit, temp_conversion, volume_ml, volume_rate_ml_s};

/// The DBC files shipped with fueltwin, built into the binary so that a replay works from any
/// directory; found by file name when a configured path does not exist.
pub const BUILTIN_DBCS: [(&str, &str); 3] = [
    (
        "ford-cgea-powertrain.dbc",
        include_str!("../../dbc/ford-cgea-powertrain.dbc"),
    ),
    (
        "instrumentation.dbc",
        include_str!("../../dbc/instrumentation.dbc"),
    ),
    ("fueltwin.dbc", include_str!("../../dbc/fueltwin.dbc")),
];

// ------------------------------------------------------------------------------------------
// The configuration as written.

/// What a bus is for: the vehicle's own powertrain traffic (read only, unless the config insists
/// on transmitting there) or the logger's instrumentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BusRole {
    /// The vehicle's powertrain bus.
    Vehicle,
    /// The logger's own modules (thermocouples, flow meter, GNSS).
    Instrumentation,
}

/// `[[bus]]`: one CAN interface and the DBC of its traffic.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BusSpec {
    /// Name used by sources (`bus = "vehicle"`).
    pub name: String,
    /// SocketCAN interface (`can0`); also the interface name in candump logs.
    pub interface: String,
    /// Vehicle or instrumentation bus.
    pub role: BusRole,
    /// DBC file (relative paths: from the config file's folder, then the working directory,
    /// then the DBCs built into the binary by file name).
    pub dbc: String,
}

/// A test on another signal of the same frame that says whether a value is valid.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct QualifierSpec {
    /// The qualifier signal (same message).
    pub signal: String,
    /// Raw values of the qualifier for which the value is valid.
    #[serde(default)]
    pub ok: Option<Vec<i64>>,
    /// The value is valid while this bit of the qualifier is clear (e.g. an open-circuit mask).
    #[serde(default)]
    pub bit_clear: Option<u8>,
}

/// One source of an input: a DBC signal or a flow meter.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    /// Bus name (`[[bus]] name`).
    #[serde(default)]
    pub bus: Option<String>,
    /// Message name; may be left out when the signal name is unique in the bus's DBC.
    #[serde(default)]
    pub message: Option<String>,
    /// Signal name.
    #[serde(default)]
    pub signal: Option<String>,
    /// A `[[flow_meter]]` by name, instead of bus/message/signal (for `fuel_rate_gps`).
    #[serde(default)]
    pub flow_meter: Option<String>,
    /// Unit of the signal, overriding the DBC's.
    #[serde(default)]
    pub unit: Option<String>,
    /// Canonical value = physical · scale + offset (replaces the unit conversion).
    #[serde(default)]
    pub scale: Option<f64>,
    /// See `scale`.
    #[serde(default)]
    pub offset: Option<f64>,
    /// Raw values that mean "not available" (e.g. 15 for a 4-bit gear).
    #[serde(default)]
    pub invalid_raw: Vec<i64>,
    /// Validity from another signal of the frame.
    #[serde(default)]
    pub qualifier: Option<QualifierSpec>,
}

/// `[inputs.NAME]`: where one model input comes from.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InputSpec {
    /// A value older than this (s) is missing; default per input.
    #[serde(default)]
    pub stale_after_s: Option<f64>,
    /// A non-zero value that has not changed for this long (s) while its frames keep coming is
    /// stuck (a frozen gateway or sensor) and treated as missing; 0 turns the check off;
    /// default per input ([`default_stuck_after_s`]).
    #[serde(default)]
    pub stuck_after_s: Option<f64>,
    /// Sources in priority order.
    pub sources: Vec<SourceSpec>,
}

/// Which flow-meter reading gives the rate, as written in the config.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum MeterUse {
    /// The rate signal.
    #[default]
    Rate,
    /// Differences of the totaliser.
    Total,
}

/// `[[flow_meter]]`: a volumetric fuel flow meter whose signals sit in one message.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FlowMeterSpec {
    /// Name used by `{ flow_meter = "..." }` sources.
    pub name: String,
    /// Bus name.
    pub bus: String,
    /// Message carrying the meter's signals.
    pub message: String,
    /// Volume flow rate signal.
    #[serde(default)]
    pub rate: Option<String>,
    /// Unit of the rate signal, overriding the DBC's (`mL/s`, `L/h`, ...).
    #[serde(default)]
    pub rate_unit: Option<String>,
    /// Totalised volume signal.
    #[serde(default)]
    pub total: Option<String>,
    /// Unit of the totaliser, overriding the DBC's (`mL`, `L`, ...).
    #[serde(default)]
    pub total_unit: Option<String>,
    /// Totaliser modulus in the totaliser's unit; default from the signal's width.
    #[serde(default)]
    pub total_wrap: Option<f64>,
    /// Fuel temperature signal (°C, or a DBC temperature unit).
    #[serde(default)]
    pub temperature: Option<String>,
    /// Fuel temperature while none is measured (°C).
    #[serde(default)]
    pub default_temp_c: Option<f64>,
    /// Status signal.
    #[serde(default)]
    pub status: Option<String>,
    /// Raw status values for which the rate is valid.
    #[serde(default)]
    pub status_ok: Option<Vec<i64>>,
    /// `rate` or `total`.
    #[serde(default, rename = "use")]
    pub use_: MeterUse,
    /// Window of totaliser differences (s).
    #[serde(default)]
    pub window_s: Option<f64>,
    /// Largest plausible flow (mL/s): larger jumps of the totaliser are resets.
    #[serde(default)]
    pub max_rate_ml_s: Option<f64>,
}

// ------------------------------------------------------------------------------------------
// Errors.

/// A configuration that cannot be used: which file, which key, what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapError {
    /// The configuration file.
    pub origin: String,
    /// The key, e.g. `inputs.coolant_c.sources[1].signal`.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for MapError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}: {}", self.origin, self.message)
        } else {
            write!(f, "{}: {}: {}", self.origin, self.key, self.message)
        }
    }
}

impl std::error::Error for MapError {}

// ------------------------------------------------------------------------------------------
// The compiled map.

/// A validity test, compiled.
#[derive(Debug, Clone, PartialEq)]
enum QualTest {
    Ok(Vec<i64>),
    BitClear(u8),
}

/// A signal's validity qualifier, compiled.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Qualifier {
    signal: u16,
    test: QualTest,
}

impl Qualifier {
    fn passes(&self, values: &[Option<SignalValue>]) -> bool {
        let Some(v) = values.get(usize::from(self.signal)).copied().flatten() else {
            return true;
        };
        let raw = v.raw.as_i128();
        match &self.test {
            QualTest::Ok(list) => list.iter().any(|&x| i128::from(x) == raw),
            QualTest::BitClear(b) => raw & (1i128 << b) == 0,
        }
    }

    /// A raw value of the qualifier that passes (what a simulated log writes).
    pub(crate) fn passing_raw(&self) -> (usize, u64) {
        let raw = match &self.test {
            QualTest::Ok(list) => list.first().copied().unwrap_or(0).max(0) as u64,
            QualTest::BitClear(_) => 0,
        };
        (usize::from(self.signal), raw)
    }
}

/// One signal of a message feeding one input.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct InputAction {
    pub(crate) signal: u16,
    pub(crate) channel: Channel,
    pub(crate) priority: u8,
    /// canonical = physical · scale + offset.
    pub(crate) scale: f64,
    pub(crate) offset: f64,
    invalid_raw: Vec<i64>,
    pub(crate) qualifier: Option<Qualifier>,
}

/// The signals of a flow meter in its message, with their conversions to mL/s, mL and °C.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MeterAction {
    pub(crate) meter: u16,
    /// (signal, mL/s per unit).
    pub(crate) rate: Option<(u16, f64)>,
    /// (signal, mL per unit).
    pub(crate) total: Option<(u16, f64)>,
    /// (signal, scale, offset) to °C.
    pub(crate) temp: Option<(u16, f64, f64)>,
    /// (signal, raw values meaning OK).
    pub(crate) status: Option<(u16, Vec<i64>)>,
}

#[derive(Debug, Clone, Default, PartialEq)]
struct MsgActions {
    inputs: Vec<InputAction>,
    meter: Option<MeterAction>,
}

impl MsgActions {
    fn is_empty(&self) -> bool {
        self.inputs.is_empty() && self.meter.is_none()
    }
}

/// One bus of the map: its interface, role, decoder and what each message feeds.
#[derive(Debug, Clone)]
pub struct BusMap {
    /// Bus name.
    pub name: String,
    /// SocketCAN / candump interface name.
    pub interface: String,
    /// Vehicle or instrumentation.
    pub role: BusRole,
    /// The decoder of this bus's DBC.
    pub dbc: Arc<Dbc>,
    actions: Vec<MsgActions>,
}

impl BusMap {
    /// Input actions of message `msg` (by DBC message index).
    pub(crate) fn input_actions(&self, msg: usize) -> &[InputAction] {
        self.actions.get(msg).map_or(&[], |a| a.inputs.as_slice())
    }

    /// What this bus is read for, message by message (DBC order): the message index and, per
    /// signal used, its name and what it feeds (an input's column name with its priority, or
    /// a flow meter's name). For `check-config` and the start-up log.
    pub fn reads(&self) -> Vec<(usize, Vec<(String, String)>)> {
        let msgs = self.dbc.messages();
        let mut out = Vec::new();
        for (mi, a) in self.actions.iter().enumerate() {
            let Some(m) = msgs.get(mi) else { continue };
            let name = |si: u16| {
                m.signals
                    .get(usize::from(si))
                    .map_or_else(|| format!("#{si}"), |s| s.name.clone())
            };
            let mut used: Vec<(String, String)> = a
                .inputs
                .iter()
                .map(|i| {
                    (
                        name(i.signal),
                        format!("{} (source {})", i.channel.column(), i.priority + 1),
                    )
                })
                .collect();
            if let Some(ma) = &a.meter {
                for (what, sig) in [
                    ("rate", ma.rate.map(|r| r.0)),
                    ("total", ma.total.map(|t| t.0)),
                    ("temperature", ma.temp.map(|t| t.0)),
                    ("status", ma.status.as_ref().map(|s| s.0)),
                ] {
                    if let Some(si) = sig {
                        used.push((name(si), format!("flow meter #{} {what}", ma.meter)));
                    }
                }
            }
            if !used.is_empty() {
                out.push((mi, used));
            }
        }
        out
    }

    /// The flow-meter action of message `msg`, if a meter lives there.
    pub(crate) fn meter_action(&self, msg: usize) -> Option<&MeterAction> {
        self.actions.get(msg).and_then(|a| a.meter.as_ref())
    }

    /// Message indices that feed anything.
    pub fn used_messages(&self) -> impl Iterator<Item = usize> + '_ {
        self.actions
            .iter()
            .enumerate()
            .filter(|(_, a)| !a.is_empty())
            .map(|(i, _)| i)
    }
}

/// A flow meter of the map.
#[derive(Debug, Clone, PartialEq)]
pub struct MeterDef {
    /// Its name.
    pub name: String,
    /// Index of its bus.
    pub bus: usize,
    /// DBC message index.
    pub message: usize,
    /// Parameters of the volume → mass conversion.
    pub params: MeterParams,
    /// Priority of the meter among the `fuel_rate_gps` sources.
    pub priority: u8,
}

/// The compiled signal map: buses with their decoders, what each message feeds, staleness per
/// input, flow meters.
#[derive(Debug, Clone)]
pub struct CanMap {
    /// Where it was read from, for messages.
    pub origin: String,
    /// Buses, in config order.
    pub buses: Vec<BusMap>,
    /// Staleness limit per input (s), by [`Channel::index`].
    pub stale_after_s: [f64; CHANNEL_COUNT],
    /// Stuck limit per input (s; 0 = not checked), by [`Channel::index`].
    pub stuck_after_s: [f64; CHANNEL_COUNT],
    /// A description of each source per input, in priority order (for logs and reports).
    pub sources: [Vec<String>; CHANNEL_COUNT],
    /// Flow meters.
    pub meters: Vec<MeterDef>,
    /// The fuel whose density converts volumes (copied from the vehicle).
    pub fuel: Fuel,
    /// What the vehicle can physically do: values beyond it are rejected like values out of
    /// range ([`Plausible::for_vehicle`]; set with the vehicle, else only the speed-rate bound).
    pub plausible: Plausible,
}

impl CanMap {
    /// The map with the vehicle's fuel (volumes to mass) and physical bounds.
    pub fn set_vehicle(&mut self, v: &crate::model::Vehicle) {
        self.fuel = v.fuel.clone();
        self.plausible = Plausible::for_vehicle(v);
    }
}

/// Loads DBC files once each, finding relative paths from a base folder, the working
/// directory, or the built-in copies.
pub struct DbcResolver {
    base: Option<PathBuf>,
    cache: BTreeMap<String, Arc<Dbc>>,
}

impl DbcResolver {
    /// Resolves relative paths against `base` (the config file's folder) first.
    pub fn new(base: Option<&Path>) -> Self {
        DbcResolver {
            base: base.map(Path::to_path_buf),
            cache: BTreeMap::new(),
        }
    }

    /// Loads `spec`; the error is a sentence without the key (the caller adds it).
    pub fn load(&mut self, spec: &str) -> Result<Arc<Dbc>, String> {
        let path = Path::new(spec);
        let mut tried = Vec::new();
        let mut candidates = Vec::new();
        if path.is_absolute() {
            candidates.push(path.to_path_buf());
        } else {
            if let Some(b) = &self.base {
                candidates.push(b.join(path));
            }
            candidates.push(path.to_path_buf());
        }
        for c in candidates {
            if c.exists() {
                let key = c.display().to_string();
                if let Some(d) = self.cache.get(&key) {
                    return Ok(Arc::clone(d));
                }
                let d = Arc::new(Dbc::from_file(&c).map_err(|e| e.to_string())?);
                self.cache.insert(key, Arc::clone(&d));
                return Ok(d);
            }
            tried.push(c.display().to_string());
        }
        let file = path.file_name().and_then(|f| f.to_str()).unwrap_or("");
        if let Some((name, text)) = BUILTIN_DBCS.iter().find(|(n, _)| *n == file) {
            let key = format!("(built-in) dbc/{name}");
            if let Some(d) = self.cache.get(&key) {
                return Ok(Arc::clone(d));
            }
            let d = Arc::new(Dbc::from_text(text, &key).map_err(|e| e.to_string())?);
            self.cache.insert(key, Arc::clone(&d));
            return Ok(d);
        }
        Err(format!(
            "DBC file `{spec}` not found (tried {}; built in: {})",
            tried.join(", "),
            BUILTIN_DBCS.map(|(n, _)| n).join(", ")
        ))
    }
}

/// Default staleness of inputs read from CAN (s): fast signals go stale after a second,
/// temperatures and slow ambient signals after five.
pub fn default_can_stale_after_s() -> [f64; CHANNEL_COUNT] {
    let mut s = default_stale_after_s();
    for c in Channel::ALL {
        s[c.index()] = match c {
            Channel::Coolant
            | Channel::Oil
            | Channel::TransOil
            | Channel::Catalyst
            | Channel::Ambient
            | Channel::Baro
            | Channel::Elevation => 5.0,
            _ => 1.0,
        };
    }
    s
}

/// Default stuck limits (s; 0 = not checked). Only inputs that real sensors never hold
/// bit-for-bit for half a minute while non-zero are checked: vehicle and engine speed, engine
/// torque and fuel rate all carry noise finer than their DBC resolution. Temperatures, pedal,
/// gear, A/C, pressure, elevation and grade can legitimately stand still.
pub fn default_stuck_after_s() -> [f64; CHANNEL_COUNT] {
    let mut s = [0.0; CHANNEL_COUNT];
    for c in [
        Channel::Speed,
        Channel::EngineRpm,
        Channel::EngineTorque,
        Channel::FuelRate,
    ] {
        s[c.index()] = 30.0;
    }
    s
}

/// The whole of a signal map's configuration, as it sits in the config file.
#[derive(Debug, Clone, Copy)]
pub struct MapSpec<'a> {
    /// `[[bus]]` tables.
    pub buses: &'a [BusSpec],
    /// `[inputs.*]` tables.
    pub inputs: &'a BTreeMap<String, InputSpec>,
    /// `[[flow_meter]]` tables.
    pub flow_meters: &'a [FlowMeterSpec],
}

struct Ctx<'a> {
    origin: &'a str,
}

impl Ctx<'_> {
    fn err(&self, key: impl Into<String>, message: impl Into<String>) -> MapError {
        MapError {
            origin: self.origin.to_string(),
            key: key.into(),
            message: message.into(),
        }
    }
}

fn find_message(
    ctx: &Ctx<'_>,
    bus: &BusMap,
    key: &str,
    message: Option<&str>,
    signal: &str,
) -> Result<(usize, usize), MapError> {
    let dbc = &bus.dbc;
    if let Some(m) = message {
        let Some(mi) = dbc.messages().iter().position(|x| x.name == m) else {
            return Err(ctx.err(
                format!("{key}.message"),
                format!("no message `{m}` in {} (bus {})", dbc.source(), bus.name),
            ));
        };
        let Some(si) = dbc.messages()[mi].signal_index(signal) else {
            return Err(ctx.err(
                format!("{key}.signal"),
                format!(
                    "message {m} in {} has no signal `{signal}` (it has {})",
                    dbc.source(),
                    dbc.messages()[mi]
                        .signals
                        .iter()
                        .map(|s| s.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        };
        return Ok((mi, si));
    }
    let hits: Vec<(usize, usize)> = dbc
        .messages()
        .iter()
        .enumerate()
        .filter_map(|(mi, m)| m.signal_index(signal).map(|si| (mi, si)))
        .collect();
    match hits.as_slice() {
        [one] => Ok(*one),
        [] => Err(ctx.err(
            format!("{key}.signal"),
            format!(
                "no signal `{signal}` in {} (bus {})",
                dbc.source(),
                bus.name
            ),
        )),
        many => Err(ctx.err(
            key.to_string(),
            format!(
                "signal `{signal}` is in several messages of {} ({}); give `message`",
                dbc.source(),
                many.iter()
                    .map(|&(mi, _)| dbc.messages()[mi].name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )),
    }
}

fn bus_index(ctx: &Ctx<'_>, buses: &[BusMap], key: &str, name: &str) -> Result<usize, MapError> {
    buses.iter().position(|b| b.name == name).ok_or_else(|| {
        ctx.err(
            key.to_string(),
            format!(
                "no bus `{name}` (the buses are {})",
                buses
                    .iter()
                    .map(|b| b.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )
    })
}

fn positive(
    ctx: &Ctx<'_>,
    key: String,
    v: Option<f64>,
    default: f64,
    hi: f64,
) -> Result<f64, MapError> {
    match v {
        None => Ok(default),
        Some(x) if x.is_finite() && x > 0.0 && x <= hi => Ok(x),
        Some(x) => Err(ctx.err(key, format!("{x} must be above 0 and at most {hi}"))),
    }
}

impl CanMap {
    /// Builds the map: loads each bus's DBC through `dbcs`, checks every reference, and works
    /// out each conversion. `fuel` converts volumes to mass.
    pub fn build(
        spec: MapSpec<'_>,
        origin: &str,
        dbcs: &mut DbcResolver,
        fuel: &Fuel,
    ) -> Result<CanMap, MapError> {
        let ctx = Ctx { origin };
        if spec.buses.is_empty() {
            return Err(ctx.err("bus", "at least one [[bus]] is needed"));
        }
        let mut buses: Vec<BusMap> = Vec::new();
        for (i, b) in spec.buses.iter().enumerate() {
            let key = format!("bus[{i}]");
            if b.name.trim().is_empty() {
                return Err(ctx.err(format!("{key}.name"), "empty bus name"));
            }
            if b.interface.trim().is_empty() || b.interface.len() > 64 {
                return Err(ctx.err(
                    format!("{key}.interface"),
                    "interface names have 1 to 64 characters",
                ));
            }
            if let Some(o) = buses.iter().find(|o| o.name == b.name) {
                return Err(ctx.err(
                    format!("{key}.name"),
                    format!("bus `{}` is defined twice", o.name),
                ));
            }
            if let Some(o) = buses.iter().find(|o| o.interface == b.interface) {
                return Err(ctx.err(
                    format!("{key}.interface"),
                    format!("interface `{}` is already bus `{}`", b.interface, o.name),
                ));
            }
            let dbc = dbcs
                .load(&b.dbc)
                .map_err(|m| ctx.err(format!("{key}.dbc"), m))?;
            let n = dbc.messages().len();
            buses.push(BusMap {
                name: b.name.clone(),
                interface: b.interface.clone(),
                role: b.role,
                dbc,
                actions: vec![MsgActions::default(); n],
            });
        }
        // Flow meters first, so that sources can refer to them.
        let mut meters: Vec<MeterDef> = Vec::new();
        let mut meter_actions: Vec<MeterAction> = Vec::new();
        for (i, f) in spec.flow_meters.iter().enumerate() {
            let key = format!("flow_meter[{i}]");
            if meters.iter().any(|m| m.name == f.name) {
                return Err(ctx.err(
                    format!("{key}.name"),
                    format!("flow meter `{}` is defined twice", f.name),
                ));
            }
            let bi = bus_index(&ctx, &buses, &format!("{key}.bus"), &f.bus)?;
            let bus = &buses[bi];
            let Some(mi) = bus.dbc.messages().iter().position(|m| m.name == f.message) else {
                return Err(ctx.err(
                    format!("{key}.message"),
                    format!(
                        "no message `{}` in {} (bus {})",
                        f.message,
                        bus.dbc.source(),
                        bus.name
                    ),
                ));
            };
            let msg = &bus.dbc.messages()[mi];
            let sig = |field: &str, name: &Option<String>| -> Result<Option<usize>, MapError> {
                match name {
                    None => Ok(None),
                    Some(n) => msg.signal_index(n).map(Some).ok_or_else(|| {
                        ctx.err(
                            format!("{key}.{field}"),
                            format!(
                                "message {} in {} has no signal `{n}`",
                                msg.name,
                                bus.dbc.source()
                            ),
                        )
                    }),
                }
            };
            let rate = sig("rate", &f.rate)?;
            let total = sig("total", &f.total)?;
            let temp = sig("temperature", &f.temperature)?;
            let status = sig("status", &f.status)?;
            let unit_of =
                |field: &str, si: usize, over: &Option<String>, table: fn(&str) -> Option<f64>| {
                    let u = over.clone().unwrap_or_else(|| msg.signals[si].unit.clone());
                    table(&norm_unit(&u)).ok_or_else(|| {
                        ctx.err(
                            format!("{key}.{field}"),
                            format!(
                                "unit `{u}` of signal {} is not a volume{}; set `{field}_unit`",
                                msg.signals[si].name,
                                if field == "rate" {
                                    " flow (mL/s, L/h, ...)"
                                } else {
                                    " (mL, L, ...)"
                                }
                            ),
                        )
                    })
                };
            let rate = match rate {
                Some(si) => Some((
                    si as u16,
                    unit_of("rate", si, &f.rate_unit, volume_rate_ml_s)?,
                )),
                None => None,
            };
            let total = match total {
                Some(si) => Some((si as u16, unit_of("total", si, &f.total_unit, volume_ml)?)),
                None => None,
            };
            match (f.use_, rate, total) {
                (MeterUse::Rate, None, _) => {
                    return Err(
                        ctx.err(format!("{key}.use"), "use = \"rate\" needs a `rate` signal")
                    )
                }
                (MeterUse::Total, _, None) => {
                    return Err(ctx.err(
                        format!("{key}.use"),
                        "use = \"total\" needs a `total` signal",
                    ))
                }
                _ => {}
            }
            let temp = match temp {
                Some(si) => {
                    let u = &msg.signals[si].unit;
                    let (k, o) = temp_conversion(&norm_unit(u)).ok_or_else(|| {
                        ctx.err(
                            format!("{key}.temperature"),
                            format!(
                                "unit `{u}` of signal {} is not a temperature",
                                msg.signals[si].name
                            ),
                        )
                    })?;
                    Some((si as u16, k, o))
                }
                None => None,
            };
            let status =
                status.map(|si| (si as u16, f.status_ok.clone().unwrap_or_else(|| vec![0])));
            if f.status_ok.is_some() && status.is_none() {
                return Err(ctx.err(
                    format!("{key}.status_ok"),
                    "given without a `status` signal",
                ));
            }
            let wrap_ml = match (total, f.total_wrap) {
                (Some((_, k)), Some(w)) if w.is_finite() && w > 0.0 => w * k,
                (_, Some(w)) => {
                    return Err(ctx.err(
                        format!("{key}.total_wrap"),
                        format!("{w}: must be a positive volume, with a `total` signal"),
                    ))
                }
                (Some((si, k)), None) => {
                    let s = &msg.signals[usize::from(si)];
                    if s.value_type == crate::can::ValueType::Unsigned && s.length_bits < 64 {
                        (1u64 << s.length_bits) as f64 * s.factor.abs() * k
                    } else {
                        0.0
                    }
                }
                (None, None) => 0.0,
            };
            let default_temp_c = f.default_temp_c.unwrap_or(15.0);
            if !(-60.0..=100.0).contains(&default_temp_c) {
                return Err(ctx.err(
                    format!("{key}.default_temp_c"),
                    "must lie between -60 and 100 °C",
                ));
            }
            let params = MeterParams {
                source: match f.use_ {
                    MeterUse::Rate => RateSource::Rate,
                    MeterUse::Total => RateSource::Total,
                },
                wrap_ml,
                max_rate_ml_s: positive(
                    &ctx,
                    format!("{key}.max_rate_ml_s"),
                    f.max_rate_ml_s,
                    50.0,
                    10_000.0,
                )?,
                window_s: positive(&ctx, format!("{key}.window_s"), f.window_s, 1.0, 60.0)?,
                max_gap_s: 5.0,
                default_temp_c,
            };
            meter_actions.push(MeterAction {
                meter: meters.len() as u16,
                rate,
                total,
                temp,
                status,
            });
            meters.push(MeterDef {
                name: f.name.clone(),
                bus: bi,
                message: mi,
                params,
                priority: u8::MAX,
            });
        }

        let mut stale = default_can_stale_after_s();
        let mut stuck = default_stuck_after_s();
        let mut sources: [Vec<String>; CHANNEL_COUNT] = Default::default();
        for (name, input) in spec.inputs {
            let key = format!("inputs.{name}");
            let Some(ch) = Channel::from_column(name) else {
                return Err(ctx.err(
                    key,
                    format!(
                        "not an input; the inputs are {}",
                        Channel::ALL.map(|c| c.column()).join(", ")
                    ),
                ));
            };
            if let Some(s) = input.stale_after_s {
                if !(s.is_finite() && s > 0.0 && s <= 3600.0) {
                    return Err(ctx.err(
                        format!("{key}.stale_after_s"),
                        format!("{s}: must be above 0 and at most 3600 s"),
                    ));
                }
                stale[ch.index()] = s;
            }
            if let Some(s) = input.stuck_after_s {
                if !(s.is_finite() && (0.0..=86_400.0).contains(&s)) {
                    return Err(ctx.err(
                        format!("{key}.stuck_after_s"),
                        format!("{s}: must be 0 (off) to 86400 s"),
                    ));
                }
                stuck[ch.index()] = s;
            }
            if input.sources.is_empty() {
                return Err(ctx.err(
                    format!("{key}.sources"),
                    "no sources: remove the input or add one",
                ));
            }
            if input.sources.len() > MAX_SOURCES {
                return Err(ctx.err(
                    format!("{key}.sources"),
                    format!("{} sources, at most {MAX_SOURCES}", input.sources.len()),
                ));
            }
            for (p, s) in input.sources.iter().enumerate() {
                let skey = format!("{key}.sources[{p}]");
                if let Some(fm) = &s.flow_meter {
                    if s.bus.is_some()
                        || s.message.is_some()
                        || s.signal.is_some()
                        || s.unit.is_some()
                        || s.scale.is_some()
                        || s.offset.is_some()
                        || s.qualifier.is_some()
                        || !s.invalid_raw.is_empty()
                    {
                        return Err(ctx.err(skey, "a flow_meter source takes no other keys (set them in its [[flow_meter]])"));
                    }
                    if ch != Channel::FuelRate {
                        return Err(ctx.err(skey, "flow meters feed only fuel_rate_gps"));
                    }
                    let Some(m) = meters.iter_mut().find(|m| &m.name == fm) else {
                        return Err(ctx.err(
                            format!("{skey}.flow_meter"),
                            format!("no [[flow_meter]] named `{fm}`"),
                        ));
                    };
                    if m.priority != u8::MAX {
                        return Err(ctx.err(
                            format!("{skey}.flow_meter"),
                            format!("flow meter `{fm}` is used twice"),
                        ));
                    }
                    m.priority = p as u8;
                    sources[ch.index()].push(format!("flow meter {fm}"));
                    continue;
                }
                let (Some(bus_name), Some(signal)) = (&s.bus, &s.signal) else {
                    return Err(ctx.err(skey, "a source needs `bus` and `signal` (and usually `message`), or `flow_meter`"));
                };
                let bi = bus_index(&ctx, &buses, &format!("{skey}.bus"), bus_name)?;
                let (mi, si) = find_message(&ctx, &buses[bi], &skey, s.message.as_deref(), signal)?;
                let bus = &buses[bi];
                let msg = &bus.dbc.messages()[mi];
                let sdef = &msg.signals[si];
                let (scale, offset) = match (&s.unit, s.scale, s.offset) {
                    (Some(_), Some(_), _) | (Some(_), _, Some(_)) => {
                        return Err(ctx.err(skey, "give `unit` or `scale`/`offset`, not both"))
                    }
                    (_, Some(_), _) | (_, _, Some(_)) => {
                        let k = s.scale.unwrap_or(1.0);
                        let o = s.offset.unwrap_or(0.0);
                        if !(k.is_finite() && o.is_finite() && k != 0.0) {
                            return Err(ctx.err(
                                format!("{skey}.scale"),
                                "scale must be finite and not 0, offset finite",
                            ));
                        }
                        (k, o)
                    }
                    (u, None, None) => {
                        let unit = u.clone().unwrap_or_else(|| sdef.unit.clone());
                        unit_conversion(ch, &unit, fuel.density_kg_per_l).ok_or_else(|| {
                            ctx.err(
                                format!("{skey}{}", if u.is_some() { ".unit" } else { "" }),
                                format!(
                                    "unit `{unit}` of {}.{} cannot be converted to {} ({}); set `unit` or `scale`/`offset`",
                                    msg.name,
                                    sdef.name,
                                    ch.column(),
                                    canonical_unit(ch)
                                ),
                            )
                        })?
                    }
                };
                let qualifier = match &s.qualifier {
                    None => None,
                    Some(q) => {
                        let Some(qi) = msg.signal_index(&q.signal) else {
                            return Err(ctx.err(
                                format!("{skey}.qualifier.signal"),
                                format!("message {} has no signal `{}`", msg.name, q.signal),
                            ));
                        };
                        let test = match (&q.ok, q.bit_clear) {
                            (Some(list), None) if !list.is_empty() => QualTest::Ok(list.clone()),
                            (None, Some(b)) if b < 64 => QualTest::BitClear(b),
                            _ => {
                                return Err(ctx.err(
                                    format!("{skey}.qualifier"),
                                    "give either `ok = [raw values]` or `bit_clear = N` (0..63)",
                                ))
                            }
                        };
                        Some(Qualifier {
                            signal: qi as u16,
                            test,
                        })
                    }
                };
                sources[ch.index()].push(format!("{} {}.{}", bus.name, msg.name, sdef.name));
                buses[bi].actions[mi].inputs.push(InputAction {
                    signal: si as u16,
                    channel: ch,
                    priority: p as u8,
                    scale,
                    offset,
                    invalid_raw: s.invalid_raw.clone(),
                    qualifier,
                });
            }
        }
        for (m, a) in meters.iter().zip(meter_actions) {
            if m.priority == u8::MAX {
                return Err(ctx.err(
                    "inputs.fuel_rate_gps.sources",
                    format!(
                        "flow meter `{}` is defined but not used: add {{ flow_meter = \"{}\" }}",
                        m.name, m.name
                    ),
                ));
            }
            let slot = &mut buses[m.bus].actions[m.message];
            if slot.meter.is_some() {
                return Err(ctx.err(
                    "flow_meter",
                    format!(
                        "two flow meters in message {}",
                        buses[m.bus].dbc.messages()[m.message].name
                    ),
                ));
            }
            slot.meter = Some(a);
        }
        if sources[Channel::Speed.index()].is_empty() {
            return Err(ctx.err(
                "inputs.speed_kph",
                "vehicle speed is required: give it at least one source",
            ));
        }
        Ok(CanMap {
            origin: origin.to_string(),
            buses,
            stale_after_s: stale,
            stuck_after_s: stuck,
            sources,
            meters,
            fuel: fuel.clone(),
            plausible: Plausible::default(),
        })
    }

    /// The map with buses read from other interfaces, as canplayer's `IFACE=LOGIFACE` maps them
    /// (`renames`: bus name → interface name as it appears in the log). An unknown bus name, or
    /// two buses on one interface, is an error listing the bus names.
    pub fn with_interfaces(&self, renames: &[(String, String)]) -> Result<CanMap, String> {
        let mut m = self.clone();
        for (bus, iface) in renames {
            let Some(b) = m.buses.iter_mut().find(|b| &b.name == bus) else {
                return Err(format!(
                    "no bus `{bus}` in {}; its buses are {}",
                    self.origin,
                    self.buses
                        .iter()
                        .map(|b| format!("{} (on {})", b.name, b.interface))
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            };
            b.interface = iface.clone();
        }
        for (i, b) in m.buses.iter().enumerate() {
            if let Some(o) = m.buses[..i].iter().find(|o| o.interface == b.interface) {
                return Err(format!(
                    "buses {} and {} would both read interface {}; map each to its own",
                    o.name, b.name, b.interface
                ));
            }
        }
        Ok(m)
    }

    /// The bus whose interface (or name) is `iface`.
    pub fn bus_for_interface(&self, iface: &str) -> Option<usize> {
        self.buses
            .iter()
            .position(|b| b.interface == iface)
            .or_else(|| self.buses.iter().position(|b| b.name == iface))
    }
}

/// Canonical unit of an input, for messages.
pub fn canonical_unit(ch: Channel) -> &'static str {
    match ch {
        Channel::Speed => "km/h",
        Channel::EngineRpm => "rpm",
        Channel::Pedal | Channel::Grade => "%",
        Channel::Gear | Channel::AcOn => "no unit",
        Channel::EngineTorque => "N·m",
        Channel::Coolant
        | Channel::Oil
        | Channel::TransOil
        | Channel::Catalyst
        | Channel::Ambient => "°C",
        Channel::Baro => "kPa",
        Channel::Elevation => "m",
        Channel::FuelRate => "g/s",
    }
}

// ------------------------------------------------------------------------------------------
// Decoding.

/// What became of one frame, for the health counters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrameOutcome {
    /// Decoded (perhaps partly: see `problem`); `samples` values went out.
    Decoded {
        /// DBC message index.
        message: usize,
        /// What was wrong with the frame, if anything.
        problem: Option<FrameProblem>,
        /// Samples produced.
        samples: u32,
    },
    /// No message of the bus's DBC has this identifier.
    UnknownId,
    /// An error frame (bus errors, controller problems, bus-off).
    ErrorFrame,
    /// A remote frame.
    Remote,
}

/// Counters of what the decoder rejected, beyond the frame outcomes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeCounters {
    /// Values outside the input's physical range (sensor faults).
    pub out_of_range: u64,
    /// Values marked invalid by `invalid_raw` or a qualifier.
    pub invalid: u64,
    /// Totaliser resets seen.
    pub meter_resets: u64,
    /// Totaliser wraps seen.
    pub meter_wraps: u64,
}

/// Decodes the frames of one bus into [`Sample`]s; owns the state of the flow meters on it.
pub struct BusDecoder {
    map: Arc<CanMap>,
    bus: usize,
    values: Vec<Option<SignalValue>>,
    meters: Vec<Option<FlowMeter>>,
    /// The vehicle's physical bounds with this bus's speed-rate state.
    plausible: Plausible,
    /// What was rejected so far.
    pub counters: DecodeCounters,
}

impl BusDecoder {
    /// A decoder for bus `bus` of `map`.
    pub fn new(map: Arc<CanMap>, bus: usize) -> Self {
        let n = map.buses.get(bus).map_or(0, |b| b.dbc.max_signals());
        let meters = map
            .meters
            .iter()
            .map(|m| (m.bus == bus).then(|| FlowMeter::new(m.params, map.fuel.clone())))
            .collect();
        BusDecoder {
            plausible: map.plausible.clone(),
            map,
            bus,
            values: vec![None; n],
            meters,
            counters: DecodeCounters::default(),
        }
    }

    /// The map this decoder applies.
    pub fn map(&self) -> &Arc<CanMap> {
        &self.map
    }

    /// The flow meter state of meter `i` (if it is on this bus).
    pub fn meter(&self, i: usize) -> Option<&FlowMeter> {
        self.meters.get(i).and_then(Option::as_ref)
    }

    /// Decodes `frame`, seen at `t_s`, passing each value it yields to `sink`.
    #[inline]
    pub fn on_frame(
        &mut self,
        t_s: f64,
        frame: &CanFrame,
        mut sink: impl FnMut(Sample),
    ) -> FrameOutcome {
        if frame.is_error() {
            return FrameOutcome::ErrorFrame;
        }
        if frame.is_remote() {
            return FrameOutcome::Remote;
        }
        let bus = &self.map.buses[self.bus];
        let Some(mi) = bus.dbc.message_index(frame.id(), frame.is_extended()) else {
            return FrameOutcome::UnknownId;
        };
        let acts = &bus.actions[mi];
        let msg = &bus.dbc.messages()[mi];
        if acts.is_empty() {
            // Known but unused: check the length only, do not decode.
            let problem = match frame.len().cmp(&msg.size_bytes) {
                std::cmp::Ordering::Less => Some(FrameProblem::Short {
                    got: frame.len(),
                    expected: msg.size_bytes,
                }),
                std::cmp::Ordering::Greater => Some(FrameProblem::Long {
                    got: frame.len(),
                    expected: msg.size_bytes,
                }),
                std::cmp::Ordering::Equal => None,
            };
            return FrameOutcome::Decoded {
                message: mi,
                problem,
                samples: 0,
            };
        }
        let decoded = msg.decode_to_slice(frame.data(), &mut self.values);
        let mut samples = 0u32;
        for a in &acts.inputs {
            let Some(v) = self.values.get(usize::from(a.signal)).copied().flatten() else {
                continue;
            };
            if !a.invalid_raw.is_empty() {
                let raw = v.raw.as_i128();
                if a.invalid_raw.iter().any(|&x| i128::from(x) == raw) {
                    self.counters.invalid += 1;
                    continue;
                }
            }
            if let Some(q) = &a.qualifier {
                if !q.passes(&self.values) {
                    self.counters.invalid += 1;
                    continue;
                }
            }
            let x = v.physical * a.scale + a.offset;
            let (lo, hi) = a.channel.valid_range();
            if !(x.is_finite()
                && (lo..=hi).contains(&x)
                && self.plausible.accept(a.channel, a.priority, t_s, x))
            {
                self.counters.out_of_range += 1;
                continue;
            }
            samples += 1;
            sink(Sample {
                channel: a.channel,
                priority: a.priority,
                t_s,
                value: x,
            });
        }
        if let Some(m) = &acts.meter {
            let get = |s: u16| self.values.get(usize::from(s)).copied().flatten();
            let reading = MeterReading {
                rate_ml_s: m.rate.and_then(|(s, k)| get(s).map(|v| v.physical * k)),
                total_ml: m.total.and_then(|(s, k)| get(s).map(|v| v.physical * k)),
                temp_c: m
                    .temp
                    .and_then(|(s, k, o)| get(s).map(|v| v.physical * k + o)),
                status_ok: m.status.as_ref().is_none_or(|(s, ok)| {
                    get(*s).is_none_or(|v| ok.iter().any(|&x| i128::from(x) == v.raw.as_i128()))
                }),
            };
            let def = &self.map.meters[usize::from(m.meter)];
            if let Some(Some(fm)) = self.meters.get_mut(usize::from(m.meter)) {
                let (gps, step) = fm.update(t_s, &reading);
                match step {
                    Some(TotalStep::Reset) => self.counters.meter_resets += 1,
                    Some(TotalStep::Wrapped(_)) => self.counters.meter_wraps += 1,
                    _ => {}
                }
                if let Some(g) = gps {
                    let (lo, hi) = Channel::FuelRate.valid_range();
                    if g.is_finite()
                        && (lo..=hi).contains(&g)
                        && self
                            .plausible
                            .accept(Channel::FuelRate, def.priority, t_s, g)
                    {
                        samples += 1;
                        sink(Sample {
                            channel: Channel::FuelRate,
                            priority: def.priority,
                            t_s,
                            value: g,
                        });
                    } else {
                        self.counters.out_of_range += 1;
                    }
                }
            }
        }
        FrameOutcome::Decoded {
            message: mi,
            problem: decoded.problem,
            samples,
        }
    }
}

// ------------------------------------------------------------------------------------------
// Offline: a candump log to a trace.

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
    while let Some(rec) = reader.read_record() {
        let rec = match rec {
            Ok(r) => r,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::CanFrame;

    fn fuel() -> Fuel {
        Fuel {
            density_kg_per_l: 0.745,
            expansion_per_k: 0.00095,
            lhv_j_per_kg: 42.6e6,
        }
    }

    #[derive(Deserialize)]
    struct File {
        bus: Vec<BusSpec>,
        #[serde(default)]
        inputs: BTreeMap<String, InputSpec>,
        #[serde(default)]
        flow_meter: Vec<FlowMeterSpec>,
    }

    fn build(text: &str) -> Result<CanMap, MapError> {
        let f: File = toml::from_str(text).map_err(|e| MapError {
            origin: "t.toml".into(),
            key: String::new(),
            message: e.to_string(),
        })?;
        CanMap::build(
            MapSpec {
                buses: &f.bus,
                inputs: &f.inputs,
                flow_meters: &f.flow_meter,
            },
            "t.toml",
            &mut DbcResolver::new(None),
            &fuel(),
        )
    }

    const BUSES: &str = r#"
[[bus]]
name = "vehicle"
interface = "can0"
role = "vehicle"
dbc = "dbc/ford-cgea-powertrain.dbc"
[[bus]]
name = "instrumentation"
interface = "can1"
role = "instrumentation"
dbc = "dbc/instrumentation.dbc"
"#;

    #[test]
    fn errors_name_the_key() {
        let e = build(&format!(
            "{BUSES}\n[inputs.speed_kph]\nsources = [{{ bus = \"vehicle\", message = \"EngVehicleSpThrottle_CG1\", signal = \"Veh_V_Nope\" }}]\n"
        ))
        .unwrap_err();
        assert_eq!(e.key, "inputs.speed_kph.sources[0].signal", "{e}");
        assert!(e.message.contains("Veh_V_ActlEng"), "{e}");
        let e = build(&format!(
            "{BUSES}\n[inputs.speed_kph]\nsources = [{{ bus = \"body\", signal = \"Veh_V_ActlEng\" }}]\n"
        ))
        .unwrap_err();
        assert_eq!(e.key, "inputs.speed_kph.sources[0].bus");
        let e = build(&format!(
            "{BUSES}\n[inputs.coolant_c]\nsources = [{{ bus = \"vehicle\", signal = \"EngClnt_Te_Actl\" }}]\n"
        ))
        .unwrap_err();
        assert_eq!(e.key, "inputs.speed_kph", "{e}");
        let e = build(&format!(
            "{BUSES}\n[inputs.speed_kph]\nsources = [{{ bus = \"vehicle\", signal = \"Veh_V_ActlEng\", unit = \"furlong/fortnight\" }}]\n"
        ))
        .unwrap_err();
        assert_eq!(e.key, "inputs.speed_kph.sources[0].unit", "{e}");
        let e = build(&format!(
            "{BUSES}\n[inputs.speed_kph]\nsources = [{{ bus = \"vehicle\", signal = \"Veh_V_ActlEng\" }}]\n[inputs.fuel_rate_gps]\nsources = [{{ flow_meter = \"ffm\" }}]\n"
        ))
        .unwrap_err();
        assert_eq!(e.key, "inputs.fuel_rate_gps.sources[0].flow_meter", "{e}");
        let e = build(&format!(
            "{BUSES}\n[inputs.speed_kph]\nsources = [{{ bus = \"vehicle\", signal = \"Veh_V_ActlEng\" }}]\n[inputs.sped_kph]\nsources = []\n"
        ))
        .unwrap_err();
        assert_eq!(e.key, "inputs.sped_kph", "{e}");
    }

    /// A signal jumping out of its input's physical range (vehicle speed at the raw maximum,
    /// 655.35 km/h) is rejected and counted; the good values around it are kept.
    #[test]
    fn a_value_out_of_range_is_rejected_and_counted() {
        let map = Arc::new(
            build(&format!(
                "{BUSES}\n[inputs.speed_kph]\nsources = [{{ bus = \"vehicle\", signal = \"Veh_V_ActlEng\" }}]\n"
            ))
            .unwrap(),
        );
        let mut veh = BusDecoder::new(Arc::clone(&map), 0);
        let m = map.buses[0]
            .dbc
            .message_by_name("EngVehicleSpThrottle_CG1")
            .unwrap();
        let frame = |kph: f64| {
            let mut d = [0u8; 8];
            m.encode_named(&[("Veh_V_ActlEng", kph)], &mut d).unwrap();
            m.to_frame(&d).unwrap()
        };
        let mut b = TraceBuilder::new("x", map.stale_after_s);
        for (t, kph) in [(0.0, 50.0), (0.1, 655.35), (0.2, 50.5)] {
            veh.on_frame(t, &frame(kph), |s| {
                b.push(s);
            });
        }
        assert_eq!(veh.counters.out_of_range, 1);
        assert_eq!(b.trace.series(Channel::Speed), &[(0.0, 50.0), (0.2, 50.5)]);
    }

    #[test]
    fn priorities_and_units() {
        let map = Arc::new(
            build(&format!(
                r#"{BUSES}
[inputs.speed_kph]
sources = [{{ bus = "vehicle", signal = "Veh_V_ActlEng" }}]
[inputs.coolant_c]
stale_after_s = 2.0
sources = [
  {{ bus = "instrumentation", message = "TCM_Temperatures", signal = "TcCoolant_C", qualifier = {{ signal = "TcOpenCircuit", bit_clear = 1 }} }},
  {{ bus = "vehicle", signal = "EngClnt_Te_Actl" }},
]
[inputs.baro_kpa]
sources = [{{ bus = "vehicle", signal = "AirAmb_P_Actl" }}]
"#
            ))
            .unwrap(),
        );
        assert_eq!(map.sources[Channel::Coolant.index()].len(), 2);
        let mut veh = BusDecoder::new(Arc::clone(&map), 0);
        let mut ins = BusDecoder::new(Arc::clone(&map), 1);
        let enc = |bus: usize, name: &str, vals: &[(&str, f64)]| {
            let m = map.buses[bus].dbc.message_by_name(name).unwrap();
            let mut d = [0u8; 8];
            m.encode_named(vals, &mut d).unwrap();
            m.to_frame(&d).unwrap()
        };
        let mut b = TraceBuilder::new("x", map.stale_after_s);
        // ECU coolant at 0 s and 1 s; thermocouple from 0.5 s; ECU again at 1.0 is dropped
        // (thermocouple fresh), at 4.0 s taken (thermocouple stale after 2 s).
        let ecu = |c: f64| enc(0, "Engine_Data_6", &[("EngClnt_Te_Actl", c)]);
        let tc = |c: f64, open: f64| {
            enc(
                1,
                "TCM_Temperatures",
                &[("TcBank", 0.0), ("TcCoolant_C", c), ("TcOpenCircuit", open)],
            )
        };
        veh.on_frame(0.0, &ecu(40.0), |s| {
            b.push(s);
        });
        ins.on_frame(0.5, &tc(41.5, 0.0), |s| {
            b.push(s);
        });
        veh.on_frame(1.0, &ecu(40.0), |s| {
            b.push(s);
        });
        ins.on_frame(1.5, &tc(41.6, 2.0), |s| {
            b.push(s);
        }); // open circuit: invalid
        veh.on_frame(4.0, &ecu(42.0), |s| {
            b.push(s);
        });
        let s = b.trace.series(Channel::Coolant);
        assert_eq!(s, &[(0.0, 40.0), (0.5, 41.5), (4.0, 42.0)]);
        assert_eq!(ins.counters.invalid, 1);
        // mbar → kPa: raw 51 → 1010 mbar → 101.0 kPa.
        veh.on_frame(
            5.0,
            &enc(0, "Engine_Data_7_CG1", &[("AirAmb_P_Actl", 1010.0)]),
            |s| {
                b.push(s);
            },
        );
        assert_eq!(b.trace.series(Channel::Baro), &[(5.0, 101.0)]);
        // Unknown identifier, error frame.
        assert_eq!(
            veh.on_frame(
                6.0,
                &CanFrame::new_classic(0x7AB, false, &[0; 8]).unwrap(),
                |_| {}
            ),
            FrameOutcome::UnknownId
        );
        assert_eq!(
            veh.on_frame(6.0, &CanFrame::new_error(0x40, &[0; 8]).unwrap(), |_| {}),
            FrameOutcome::ErrorFrame
        );
    }

    #[test]
    fn flow_meter_volume_to_mass_with_temperature() {
        let map = Arc::new(
            build(&format!(
                r#"{BUSES}
[inputs.speed_kph]
sources = [{{ bus = "vehicle", signal = "Veh_V_ActlEng" }}]
[inputs.fuel_rate_gps]
sources = [{{ flow_meter = "ffm" }}]
[[flow_meter]]
name = "ffm"
bus = "instrumentation"
message = "FFM_FuelFlow"
rate = "FuelRate_mLps"
total = "FuelTotal_mL"
temperature = "FuelTemp_C"
status = "FfmStatus"
status_ok = [0, 1]
"#
            ))
            .unwrap(),
        );
        assert!((map.meters[0].params.wrap_ml - 42_949_672.96).abs() < 1e-6);
        let mut ins = BusDecoder::new(Arc::clone(&map), 1);
        let m = map.buses[1].dbc.message_by_name("FFM_FuelFlow").unwrap();
        let mut d = [0u8; 8];
        m.encode_named(
            &[
                ("FuelRate_mLps", 2.0),
                ("FuelTotal_mL", 100.0),
                ("FuelTemp_C", 35.0),
                ("FfmStatus", 0.0),
            ],
            &mut d,
        )
        .unwrap();
        let mut got = Vec::new();
        ins.on_frame(1.0, &m.to_frame(&d).unwrap(), |s| got.push(s));
        let rho = fuel().density_at(35.0);
        assert_eq!(got.len(), 1);
        assert!((got[0].value - 2.0 * rho).abs() < 1e-9, "{got:?}");
        m.encode_named(&[("FuelRate_mLps", 2.0), ("FfmStatus", 4.0)], &mut d)
            .unwrap();
        got.clear();
        ins.on_frame(1.1, &m.to_frame(&d).unwrap(), |s| got.push(s));
        assert!(got.is_empty(), "sensor fault status gives no rate");
    }

    #[test]
    fn candump_log_with_bad_lines_and_other_interfaces() {
        let map = Arc::new(
            build(&format!(
                "{BUSES}\n[inputs.speed_kph]\nsources = [{{ bus = \"vehicle\", signal = \"Veh_V_ActlEng\" }}]\n"
            ))
            .unwrap(),
        );
        let m = map.buses[0]
            .dbc
            .message_by_name("EngVehicleSpThrottle_CG1")
            .unwrap();
        let mut d = [0u8; 8];
        m.encode_named(&[("Veh_V_ActlEng", 50.0)], &mut d).unwrap();
        let hex: String = d.iter().map(|b| format!("{b:02X}")).collect();
        let log = format!(
            "(1700000000.000000) can0 201#{hex}\n(1700000000.010000) can0 201#ZZ\n(1700000000.020000) can7 201#{hex}\n(1700000000.100000) can0 201#{hex}\n(1700000000.200000) can0 201#0102\n"
        );
        let (t, st) = read_candump(log.as_bytes(), "x.log", &map);
        assert_eq!(st.frames, 4);
        assert_eq!(st.bad_lines, 1);
        assert_eq!(st.other_interface, 1);
        assert_eq!(st.frame_problems, 1);
        assert_eq!(t.series(Channel::Speed), &[(0.0, 50.0), (0.1, 50.0)]);
        assert!(
            t.warnings.iter().any(|w| w.contains("line 2")),
            "{:?}",
            t.warnings
        );
        assert!(
            t.warnings.iter().any(|w| w.contains("can7")),
            "{:?}",
            t.warnings
        );
        assert!(
            t.warnings
                .iter()
                .any(|w| w.contains("line 5") && w.contains("0x201")),
            "{:?}",
            t.warnings
        );
        assert_eq!(st.start_us, Some(1_700_000_000_000_000));
    }
}
