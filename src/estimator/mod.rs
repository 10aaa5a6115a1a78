//! One 100 ms step of the estimator: inputs → model → estimate.
//!
//! `Estimator` is a plain state machine with no clock, no I/O and no allocation per step, so the
//! daemon, replay, diagnose and calibrate all drive the same core, and a log replayed offline
//! gives bit for bit the estimates the daemon produced live. Time is whatever the caller's `dt`
//! says.

mod base;
mod conditioning;
mod derived;
mod lanes;

use crate::model::bounds::Bounds;
use crate::model::cabin;
use crate::model::driveline::RPM_PER_RAD_S;
use crate::model::engine::{engine, max_power_w, FrictionCurve, ViscosityTracker};
use crate::model::gear_infer::{gear_for_step, GearInference};
use crate::model::powertrain::{ChainInputs, FixedChain};
use crate::model::road_load::{road_load_with, RoadLoad};
use crate::model::thermal::{self, HeatRejected, HeatSources, ThermalState};
use crate::model::torque_converter::Converter;
use crate::model::{Vehicle, EFFECT_COUNT};

use base::{ac_load, Contexts, Shifts, Warmth, HOT_VISCOSITY};
use conditioning::{take_measured, Conditioning};
use derived::Derived;

/// Litres per US gallon.
pub const LITRES_PER_GALLON: f64 = 3.785_411_784;
/// Metres per mile.
pub const METRES_PER_MILE: f64 = 1_609.344;

/// The signals of one step. Only speed is required; every `None` the model supplies.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// Vehicle speed at the end of the step (m/s).
    pub speed_mps: f64,
    /// Engine speed (rpm).
    pub engine_rpm: Option<f64>,
    /// Accelerator pedal (%).
    pub pedal_pct: Option<f64>,
    /// Gear engaged, 0 neutral/park.
    pub gear: Option<u8>,
    /// Measured engine torque into the transmission (N·m): flex-plate strain gauges, or the
    /// ECU's actual torque; drives the engine-side prediction ([`Estimate::engine_side`]), not
    /// the vehicle-side one.
    pub engine_torque_nm: Option<f64>,
    pub coolant_c: Option<f64>,
    pub oil_c: Option<f64>,
    pub trans_oil_c: Option<f64>,
    pub catalyst_c: Option<f64>,
    pub ambient_c: Option<f64>,
    /// Barometric pressure (Pa).
    pub baro_pa: Option<f64>,
    /// Elevation above sea level (m).
    pub elevation_m: Option<f64>,
    /// Road grade, rise over run (-).
    pub grade: Option<f64>,
    /// A/C compressor clutch engaged.
    pub ac_on: Option<bool>,
    /// Measured fuel mass rate (g/s).
    pub fuel_gps: Option<f64>,
}

/// How measured temperatures, gear and engine speed are used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Fresh measurements replace the modelled state (the default for a data logger).
    #[default]
    Observer,
    /// The model runs on its own states and only compares against measurements (the paper's
    /// validation mode, and the forward simulation).
    Simulation,
}

/// Settings of one estimator run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    pub mode: Mode,
    /// Ambient temperature used while none is measured (°C).
    pub default_ambient_c: f64,
    /// Start state of the thermal nodes, overriding the vehicle's start temperatures (a warm
    /// restart after soak, or a known hot start).
    pub start: Option<ThermalState>,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            mode: Mode::Observer,
            default_ambient_c: 20.0,
            start: None,
        }
    }
}

/// Power flows of one step (W), for the energy balance and for diagnosis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PowerFlows {
    pub road: RoadLoad,
    /// Brake power the engine delivers (W); negative on overrun.
    pub brake_w: f64,
    pub gearbox_loss_w: f64,
    pub converter_loss_w: f64,
    pub accessories_w: f64,
    pub friction_w: f64,
    pub indicated_w: f64,
    pub service_brake_w: f64,
    pub fuel_w: f64,
    pub rejected: HeatRejected,
}

/// What one step yields. (`Default` only as a slot for [`Estimator::step_into`] to fill: all
/// zeros and `None`.)
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// Time since the first step (s).
    pub elapsed_s: f64,
    /// Vehicle speed (m/s).
    pub speed_mps: f64,
    /// Predicted fuel rate (g/s).
    pub fuel_predicted_gps: f64,
    /// Measured fuel rate (g/s).
    pub fuel_measured_gps: Option<f64>,
    /// Measured − predicted (g/s).
    pub residual_gps: Option<f64>,
    /// Cumulative predicted fuel (g).
    pub fuel_predicted_g: f64,
    /// Cumulative measured fuel (g), over the steps that had a measurement.
    pub fuel_measured_g: f64,
    /// Cumulative predicted fuel over the steps that had a measurement (g).
    pub fuel_predicted_matched_g: f64,
    /// Distance (m).
    pub distance_m: f64,
    /// Trip fuel economy from predicted and measured fuel (mpg, US).
    pub mpg_predicted: Option<f64>,
    pub mpg_measured: Option<f64>,
    /// Modelled node temperatures (°C), before this step's measurement override.
    pub modelled: ThermalState,
    /// Measured temperatures, where given: coolant, oil, transmission oil, catalyst (°C).
    pub measured_coolant_c: Option<f64>,
    pub measured_oil_c: Option<f64>,
    pub measured_trans_oil_c: Option<f64>,
    pub measured_catalyst_c: Option<f64>,
    /// Modelled gear and measured gear.
    pub gear_modelled: u8,
    pub gear_measured: Option<u8>,
    /// Modelled and measured engine speed (rpm).
    pub engine_rpm_modelled: f64,
    pub engine_rpm_measured: Option<f64>,
    /// Gear inferred from measured engine speed over wheel speed (0 clutch open or neutral);
    /// `None` without a measured engine speed or where no gear fits (see
    /// [`crate::model::gear_infer`]).
    pub gear_inferred: Option<u8>,
    /// Which physical bounds held this step back (redline, full load, a logged gear that
    /// over-speeds the engine); see [`crate::model::bounds`].
    pub bounds: Bounds,
    /// Lock-up clutch closed.
    pub locked_up: bool,
    /// Accelerator position the model implies, brake power over full-load power (%).
    pub load_pct: f64,
    /// Fuel each effect adds now (g/s), indexed by [`Effect::index`]; zero for effects off.
    pub effect_fuel_gps: [f64; EFFECT_COUNT],
    /// Predicted fuel rate with the unmeasured wind band added as head wind and as tail wind
    /// (g/s): (tail, head).
    pub wind_band_gps: (f64, f64),
    /// Ambient temperature used (°C) and air density used (kg/m³).
    pub ambient_c: f64,
    pub air_density_kg_m3: f64,
    /// Grade used (-).
    pub grade: f64,
    /// A/C compressor load applied (W).
    pub ac_w: f64,
    /// Cabin temperature at the start of the step (°C), while the `air_conditioning` effect is
    /// on.
    pub cabin_c: Option<f64>,
    pub power: PowerFlows,
    /// The engine-side prediction where engine torque is measured; `None` otherwise.
    pub engine_side: Option<EngineSide>,
}

/// The engine-side prediction of one step: measured torque and engine speed through the engine
/// model alone (friction at this step's oil viscosity, enrichment, efficiency), beside the
/// vehicle-side prediction that starts from the road load. Measured fuel minus the engine side
/// is an engine error (thermal state, enrichment, efficiency); the engine side minus the
/// vehicle side is what the road load and driveline put at the crankshaft that the measured
/// torque does not (grade, wind, mass, air density, Cd, gearbox losses). The two add up to the
/// vehicle-side residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineSide {
    /// Fuel rate predicted from measured torque and speed (g/s).
    pub fuel_predicted_gps: f64,
    /// Measured − engine-side prediction (g/s): the engine's share of the residual.
    pub residual_engine_gps: Option<f64>,
    /// Engine-side − vehicle-side prediction (g/s): the road load's and driveline's share.
    pub residual_road_gps: f64,
    /// Cumulative engine-side fuel over the steps with a measured torque (g).
    pub fuel_predicted_g: f64,
    /// Cumulative measured fuel and engine-side fuel over the steps with both (g).
    pub fuel_measured_matched_g: f64,
    pub fuel_predicted_matched_g: f64,
}

/// The estimator: parameters plus the state carried between steps.
#[derive(Debug, Clone)]
pub struct Estimator {
    vehicle: Vehicle,
    converter: Converter,
    derived: Derived,
    /// Grade filter and air-density memo (input conditioning).
    conditioning: Conditioning,
    /// The viscosity factor followed from step to step (the Vogel law's exponential is
    /// computed only now and then); `None` until the engine-thermal effect first needs it.
    viscosity: Option<ViscosityTracker>,
    config: EstimatorConfig,
    started: bool,
    prev_speed_mps: f64,
    shifts: Shifts,
    /// The gear the measured engine speed says, followed from step to step.
    gear_inference: GearInference,
    thermal: ThermalState,
    /// Cabin temperature (°C), the A/C's state: kept apart from the parameters, started from
    /// the effect's `cabin_start_c` or its soak, followed only while the effect is on.
    cabin_c: f64,
    totals: Totals,
    /// Totals of the engine-side prediction: (engine-side fuel over the steps with torque,
    /// measured and engine-side fuel over the steps with torque and a measurement) (g).
    engine_side_totals: (f64, f64, f64),
    /// Whether the step works out the fields only a reader of the estimates reads (the wind
    /// band, two of the step's powertrain evaluations; the trip's mpg; the load); see
    /// [`Estimator::set_stream_fields`].
    stream_fields: bool,
}

/// The trip's running totals.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Totals {
    /// Time since the first step (s).
    elapsed_s: f64,
    /// Distance (m).
    distance_m: f64,
    /// Predicted fuel over every step (g).
    fuel_predicted_g: f64,
    /// Measured fuel, and predicted fuel and distance over the same steps (g, g, m).
    fuel_measured_g: f64,
    fuel_predicted_matched_g: f64,
    distance_matched_m: f64,
}

impl Totals {
    /// Adds a step of `dt` seconds and `ds` metres at predicted fuel rate `fuel_gps`, with the
    /// measured rate where there is one (g/s).
    #[inline]
    fn add(&mut self, dt: f64, ds: f64, fuel_gps: f64, measured_gps: Option<f64>) {
        self.elapsed_s += dt;
        self.distance_m += ds;
        self.fuel_predicted_g += fuel_gps * dt;
        if let Some(m) = measured_gps {
            self.fuel_measured_g += m * dt;
            self.fuel_predicted_matched_g += fuel_gps * dt;
            self.distance_matched_m += ds;
        }
    }
}

impl Estimator {
    /// A new estimator for `vehicle`; the vehicle is copied so the caller may change its own.
    pub fn new(vehicle: &Vehicle, config: EstimatorConfig) -> Self {
        Estimator {
            vehicle: vehicle.clone(),
            converter: Converter::of(vehicle),
            derived: Derived::new(vehicle),
            conditioning: Conditioning::default(),
            viscosity: None,
            config,
            started: false,
            prev_speed_mps: 0.0,
            shifts: Shifts::default(),
            gear_inference: GearInference::default(),
            thermal: ThermalState::uniform(config.default_ambient_c),
            cabin_c: config.default_ambient_c,
            totals: Totals::default(),
            engine_side_totals: (0.0, 0.0, 0.0),
            stream_fields: true,
        }
    }

    /// Whether each step works out the fields only a reader of the estimates themselves reads
    /// (on by default): the wind band ([`Estimate::wind_band_gps`]), the trip's fuel economy so
    /// far ([`Estimate::mpg_predicted`], [`Estimate::mpg_measured`]) and the load
    /// ([`Estimate::load_pct`]). The stream, the daemon and the terminal view read them; a replay
    /// that keeps only the trip's summary (whose totals read none of them) turns them off and
    /// saves two of the step's powertrain evaluations, two divisions and a full-load curve,
    /// every other field bit for bit the same (nothing else depends on them). Off, the band is
    /// (NaN, NaN), the mpg `None` and the load NaN: not worked out.
    pub fn set_stream_fields(&mut self, on: bool) {
        self.stream_fields = on;
    }

    /// The vehicle this estimator runs.
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// What the next step would give, without advancing (the forward driver uses it to stay
    /// within the engine's full-load power).
    pub fn peek(&self, x: &Inputs, dt: f64) -> Estimate {
        self.clone().step(x, dt)
    }

    /// The thermal state now (for persisting and warm restarts).
    pub fn thermal_state(&self) -> ThermalState {
        self.thermal
    }

    /// The cabin temperature now (°C); meaningful while the `air_conditioning` effect is on.
    pub fn cabin_c(&self) -> f64 {
        self.cabin_c
    }

    /// The state at the first step: the configured or the effects' start temperatures (soaked
    /// to ambient where none is given), with whatever is measured in their place.
    fn start(&mut self, x: &Inputs, ambient_c: f64) {
        let fx = &self.vehicle.effects;
        let engine_start = fx.engine_thermal.start_c.unwrap_or(ambient_c);
        let trans_start = fx.transmission_thermal.start_c.unwrap_or(ambient_c);
        let mut s = self.config.start.unwrap_or(ThermalState {
            coolant_c: engine_start,
            oil_c: engine_start,
            catalyst_c: engine_start,
            trans_oil_c: trans_start,
        });
        take_measured(&mut s, x);
        self.thermal = s;
        self.cabin_c = fx
            .air_conditioning
            .cabin_start_c
            .unwrap_or_else(|| self.derived.cabin.soaked_c(ambient_c));
        self.prev_speed_mps = x.speed_mps.max(0.0);
        self.conditioning = Conditioning::start(x);
        self.started = true;
    }

    /// Advances by `dt` seconds with the inputs of this step: input conditioning
    /// ([`conditioning`]), the base chain from road load to fuel ([`base`]), the attribution
    /// lanes and the wind band ([`lanes`]), then the thermal nodes and the totals.
    pub fn step(&mut self, x: &Inputs, dt: f64) -> Estimate {
        let mut out = Estimate::default();
        self.advance(x, dt, &mut out);
        out
    }

    /// [`Estimator::step`] with the estimate written into `out` (the same bits): a caller that
    /// keeps one record and overwrites it every step (the replay loop) has the estimate
    /// written in place, where a returned one (about 500 bytes) is built and then copied.
    pub fn step_into(&mut self, x: &Inputs, dt: f64, out: &mut Estimate) {
        self.advance(x, dt, out);
    }

    /// The step itself, inlined into [`Estimator::step`] and [`Estimator::step_into`], writing
    /// the estimate into `out`: a returned estimate was built on the stack and then copied
    /// into the caller's record (about 90 instructions a step, 3 % of a whole replay).
    #[inline(always)]
    fn advance(&mut self, x: &Inputs, dt: f64, out_estimate: &mut Estimate) {
        let ambient_c = x.ambient_c.unwrap_or(self.config.default_ambient_c);
        if !self.started {
            self.start(x, ambient_c);
        }
        let v = &self.vehicle;
        let d = &self.derived;
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.1 };
        let v1 = if x.speed_mps.is_finite() {
            x.speed_mps.max(0.0)
        } else {
            self.prev_speed_mps
        };
        let v0 = self.prev_speed_mps;
        let mean_v = 0.5 * (v0 + v1);
        let ds = mean_v * dt;

        // Input conditioning: measured states (observer mode) replace the modelled ones before
        // the step; grade, air density and the rest of the road conditions.
        let modelled = self.thermal;
        let observer = self.config.mode == Mode::Observer;
        if observer {
            take_measured(&mut self.thermal, x);
        }
        let th = self.thermal;
        let cond = self.conditioning.road(v, d, x, ambient_c, ds);
        let road = road_load_with(&v.body, &d.body, &cond, v0, v1, dt);
        let wheel_w = road.total_w();

        // The base chain: warmth, accessories, gear, then wheels to fuel.
        let warmth = Warmth::of(v, d, &mut self.viscosity, &th);
        let ac = ac_load(v, d, x, ambient_c, self.cabin_c);
        let ac_w = ac.compressor_w;
        let acc_w = v.accessories.alternator_w + ac_w;
        let load = (wheel_w * d.inv_max_power_w).clamp(0.0, 1.0);
        self.shifts
            .advance(v, &d.driveline, v1, load, warmth.trans_cold, dt);
        let gear_model = self.shifts.modelled.gear;
        let inferred = self
            .gear_inference
            .infer(v, &d.driveline, mean_v, x.engine_rpm);
        let (gear_used, gear_inconsistent) = gear_for_step(
            v,
            &d.driveline,
            observer,
            x.gear,
            inferred,
            x.engine_rpm,
            gear_model,
            mean_v,
        );
        let contexts = Contexts::new(v, &d.driveline, x, observer, mean_v, load);
        let ctx = contexts.at(gear_used, warmth.trans_cold);
        let base = ChainInputs {
            wheel_w,
            accessories_w: acc_w,
            trans_oil_c: warmth.trans_oil_c,
            friction: if warmth.viscosity == HOT_VISCOSITY {
                d.hot_friction
            } else {
                FrictionCurve::new(&v.engine, warmth.viscosity)
            },
            fuel_per_indicated: warmth.enrichment * d.inv_indicated_efficiency,
            idle_rad_s: warmth.idle_rad_s,
        };
        // The estimate; `fixed` also runs the road-load lanes.
        let fixed = FixedChain::new(v, &self.converter, &ctx, &base);
        let out = fixed.run(wheel_w);
        let fuel_gps = out.engine.fuel_w * d.gps_per_w;

        // Attribution lanes and the wind band.
        let (effect_fuel_gps, wind_band_gps) = lanes::attribute(&lanes::Step {
            v,
            conv: &self.converter,
            d,
            mean_v,
            road: &road,
            cond: &cond,
            wheel_w,
            warmth: &warmth,
            ac_w,
            contexts: &contexts,
            ctx: &ctx,
            base: &base,
            fixed: &fixed,
            out: &out,
            fuel_gps,
            gear_measured: (observer && x.gear.is_some()) || gear_used != gear_model,
            hot_gear: self.shifts.hot.gear,
            wind_band: self.stream_fields,
        });

        // The engine side: measured torque at the measured (else the modelled) engine speed,
        // plus the accessories, through the engine with this step's warmth. The thermal nodes
        // stay driven by the vehicle side, so a trip without torque is what it always was.
        let measured = x.fuel_gps.filter(|f| f.is_finite());
        let engine_side = x
            .engine_torque_nm
            .filter(|t| t.is_finite())
            .map(|torque_nm| {
                let speed = x
                    .engine_rpm
                    .filter(|r| r.is_finite())
                    .map_or(out.engine_speed_rad_s, |r| r.max(0.0) / RPM_PER_RAD_S);
                let e = engine(
                    &v.engine,
                    torque_nm * speed + acc_w,
                    speed,
                    &base.friction,
                    base.fuel_per_indicated,
                    ctx.pedal_closed,
                );
                let gps = e.fuel_w * d.gps_per_w;
                let t = &mut self.engine_side_totals;
                t.0 += gps * dt;
                if let Some(m) = measured {
                    t.1 += m * dt;
                    t.2 += gps * dt;
                }
                EngineSide {
                    fuel_predicted_gps: gps,
                    residual_engine_gps: measured.map(|m| m - gps),
                    residual_road_gps: gps - fuel_gps,
                    fuel_predicted_g: t.0,
                    fuel_measured_matched_g: t.1,
                    fuel_predicted_matched_g: t.2,
                }
            });

        // Thermal nodes.
        let heat = HeatSources {
            waste_w: out.engine.fuel_w - out.engine.indicated_w,
            friction_w: out.engine.friction_w,
            fuel_kg_s: fuel_gps / 1000.0,
            driveline_loss_w: out.gearbox_loss_w + out.converter.loss_w,
        };
        let (next, rejected) =
            thermal::step(&v.thermal, &d.thermal, &th, &heat, ambient_c, mean_v, dt);
        self.thermal = next;
        let cabin_now = self.cabin_c;
        if v.effects.air_conditioning.enabled {
            self.cabin_c = cabin::step(&d.cabin, cabin_now, ambient_c, ac.cooling_w, dt);
        }

        // Totals.
        self.prev_speed_mps = v1;
        self.totals.add(dt, ds, fuel_gps, measured);
        let t = &self.totals;
        let (mpg_predicted, mpg_measured, load_pct) = if self.stream_fields {
            let pmax = max_power_w(&v.engine, &d.engine, out.engine_speed_rad_s).max(1.0);
            (
                d.mpg(t.distance_m, t.fuel_predicted_g),
                d.mpg(t.distance_matched_m, t.fuel_measured_g),
                (100.0 * out.brake_w / pmax).clamp(0.0, 100.0),
            )
        } else {
            (None, None, f64::NAN)
        };
        *out_estimate = Estimate {
            elapsed_s: t.elapsed_s,
            speed_mps: v1,
            fuel_predicted_gps: fuel_gps,
            fuel_measured_gps: measured,
            residual_gps: measured.map(|m| m - fuel_gps),
            fuel_predicted_g: t.fuel_predicted_g,
            fuel_measured_g: t.fuel_measured_g,
            fuel_predicted_matched_g: t.fuel_predicted_matched_g,
            distance_m: t.distance_m,
            mpg_predicted,
            mpg_measured,
            modelled,
            measured_coolant_c: x.coolant_c,
            measured_oil_c: x.oil_c,
            measured_trans_oil_c: x.trans_oil_c,
            measured_catalyst_c: x.catalyst_c,
            gear_modelled: gear_model,
            gear_measured: x.gear,
            engine_rpm_modelled: out.converter.pump_speed_rad_s * RPM_PER_RAD_S,
            engine_rpm_measured: x.engine_rpm,
            gear_inferred: inferred,
            bounds: Bounds {
                gear_inconsistent,
                ..out.bounds
            },
            locked_up: ctx.locked,
            load_pct,
            effect_fuel_gps,
            wind_band_gps,
            ambient_c,
            air_density_kg_m3: cond.density_kg_m3,
            grade: cond.grade,
            ac_w,
            cabin_c: v.effects.air_conditioning.enabled.then_some(cabin_now),
            power: PowerFlows {
                road,
                brake_w: out.brake_w,
                gearbox_loss_w: out.gearbox_loss_w,
                converter_loss_w: out.converter.loss_w,
                accessories_w: acc_w,
                friction_w: out.engine.friction_w,
                indicated_w: out.engine.indicated_w,
                service_brake_w: out.service_brake_w(),
                fuel_w: out.engine.fuel_w,
                rejected,
            },
            engine_side,
        };
    }
}
