//! Attribution: the fuel each active effect adds now, by running the same step with that
//! effect left out, and the fuel with the unmeasured wind band as tail and head wind.
//!
//! Grade, air density, wind and mass change only the road load, so their lanes are the same
//! chain at another wheel power: those wheel powers are gathered first and run through one tight
//! loop of the inlined chain, so their independent divisions overlap. A/C changes only the
//! accessory load on the crankshaft, after the converter, so its lane re-runs only the engine.
//! The thermal lanes change the driveline and engine and run the whole chain. The wind band's
//! two lanes run only while a reader reads the band ([`super::Estimator::set_stream_fields`]).
//!
//! Each effect's switch is tested directly (not by looping over `Effect::ALL` and matching), so
//! the step runs only the code of the effects that are on.

use crate::model::ambient::STANDARD_DENSITY_KG_M3;
use crate::model::engine::engine;
use crate::model::powertrain::{chain, ChainContext, ChainInputs, ChainOut, FixedChain};
use crate::model::road_load::{drag_power_w, RoadConditions, RoadLoad};
use crate::model::torque_converter::Converter;
use crate::model::{Effect, Vehicle, EFFECT_COUNT};

use super::base::{Contexts, Warmth};
use super::derived::Derived;

/// The step as the lanes see it: the estimate's inputs and results.
pub(super) struct Step<'a> {
    pub v: &'a Vehicle,
    pub conv: &'a Converter,
    pub d: &'a Derived,
    /// Mean speed of the step (m/s).
    pub mean_v: f64,
    pub road: &'a RoadLoad,
    pub cond: &'a RoadConditions,
    /// The estimate's wheel power (W).
    pub wheel_w: f64,
    pub warmth: &'a Warmth,
    /// A/C load of the estimate (W).
    pub ac_w: f64,
    pub contexts: &'a Contexts<'a>,
    pub ctx: &'a ChainContext,
    pub base: &'a ChainInputs,
    pub fixed: &'a FixedChain<'a>,
    pub out: &'a ChainOut,
    /// The estimate's fuel rate (g/s).
    pub fuel_gps: f64,
    /// The gear is measured (observer mode) or inferred from the measured engine speed and
    /// used, so warm oil would not change it.
    pub gear_measured: bool,
    /// Gear of the warm-oil shift schedule.
    pub hot_gear: u8,
    /// Run the wind band's two lanes (see [`super::Estimator::set_stream_fields`]).
    pub wind_band: bool,
}

/// Effects whose lanes differ from the estimate only in wheel power ([`road_load_lanes`]):
/// grade, air density, wind, vehicle mass. A new road-load effect raises it.
const ROAD_LOAD_EFFECTS: usize = 4;

/// Lanes that differ from the estimate only in wheel power: the road-load effects and the two
/// wind band lanes. (Sized to what is used: every slot is initialised every step.)
const WHEEL_LANES: usize = ROAD_LOAD_EFFECTS + 2;

/// The fuel each effect adds now (g/s, by [`Effect::index`]; zero for effects off) and the fuel
/// rate with the wind band as tail and head wind (g/s).
#[inline(always)]
pub(super) fn attribute(s: &Step) -> ([f64; EFFECT_COUNT], (f64, f64)) {
    let fx = &s.v.effects;
    let mut effect_fuel_gps = [0.0; EFFECT_COUNT];
    // Wheel powers for one loop of the fixed chain: the road-load lanes, then the band's two.
    let mut lane_w = [0.0; WHEEL_LANES];
    let mut slot = [0; ROAD_LOAD_EFFECTS];
    let n = road_load_lanes(s, &mut lane_w, &mut slot);
    if fx.air_conditioning.enabled && s.ac_w != 0.0 {
        effect_fuel_gps[Effect::AirConditioning.index()] = air_conditioning_lane(s);
    }
    if fx.engine_thermal.enabled {
        if let Some(g) = engine_thermal_lane(s) {
            effect_fuel_gps[Effect::EngineThermal.index()] = g;
        }
    }
    if fx.transmission_thermal.enabled {
        if let Some(g) = transmission_thermal_lane(s) {
            effect_fuel_gps[Effect::TransmissionThermal.index()] = g;
        }
    }
    let lanes = if s.wind_band {
        let (band, wind, rho) = (s.d.wind_band_mps, s.cond.headwind_mps, s.cond.density_kg_m3);
        lane_w[n] = s.road.total_with_drag_w(drag_at(s, rho, wind - band));
        lane_w[n + 1] = s.road.total_with_drag_w(drag_at(s, rho, wind + band));
        n + 2
    } else {
        n
    };
    // A lane at the estimate's own wheel power is the estimate (at standstill every lane is: no
    // drag, no rolling, no ascent), so it is not run again.
    let mut lane_gps = [s.fuel_gps; WHEEL_LANES];
    for (g, &w) in lane_gps.iter_mut().zip(&lane_w[..lanes]) {
        if w != s.wheel_w {
            *g = s.fixed.fuel_w(w) * s.d.gps_per_w;
        }
    }
    for (&e, g) in slot[..n].iter().zip(&lane_gps) {
        effect_fuel_gps[e] = s.fuel_gps - g;
    }
    let band_gps = if s.wind_band {
        (lane_gps[n], lane_gps[n + 1])
    } else {
        (f64::NAN, f64::NAN)
    };
    (effect_fuel_gps, band_gps)
}

/// Drag power at density `rho` (kg/m³) and head wind `wind` (m/s) at the step's speed (W).
#[inline(always)]
fn drag_at(s: &Step, rho: f64, wind: f64) -> f64 {
    drag_power_w(s.d.body.drag_area_m2, rho, s.mean_v, wind)
}

/// The wheel powers without each active road-load effect (flat, standard air, still air,
/// nominal mass) into `lane_w`, with each one's effect index in `slot`; returns how many.
#[inline(always)]
fn road_load_lanes(
    s: &Step,
    lane_w: &mut [f64; WHEEL_LANES],
    slot: &mut [usize; ROAD_LOAD_EFFECTS],
) -> usize {
    let fx = &s.v.effects;
    let (road, rho, wind) = (s.road, s.cond.density_kg_m3, s.cond.headwind_mps);
    let mut n = 0;
    let mut lane = |e: Effect, w: f64| {
        lane_w[n] = w;
        slot[n] = e.index();
        n += 1;
    };
    if fx.grade.enabled {
        lane(Effect::Grade, road.flat_total_w(&s.v.body, s.cond));
    }
    if fx.air_density.enabled {
        lane(
            Effect::AirDensity,
            road.total_with_drag_w(drag_at(s, STANDARD_DENSITY_KG_M3, wind)),
        );
    }
    if fx.wind.enabled {
        lane(Effect::Wind, road.total_with_drag_w(drag_at(s, rho, 0.0)));
    }
    if fx.vehicle_mass.enabled {
        lane(
            Effect::VehicleMass,
            road.total_at_mass_ratio_w(s.d.nominal_mass_ratio),
        );
    }
    n
}

/// The fuel the compressor adds (g/s): the engine alone again at the estimate's speed with
/// only the alternator on the crankshaft.
#[inline(always)]
fn air_conditioning_lane(s: &Step) -> f64 {
    let v = s.v;
    // Held at the estimate's brake power, which is at most the full-load power.
    let brake_hot = (s.out.converter.pump_power_w + v.accessories.alternator_w).min(s.out.brake_w);
    let e = engine(
        &v.engine,
        brake_hot,
        s.out.engine_speed_rad_s,
        &s.base.friction,
        s.base.fuel_per_indicated,
        s.ctx.pedal_closed,
    );
    s.fuel_gps - e.fuel_w * s.d.gps_per_w
}

/// The fuel a cold engine adds (g/s): the step with hot friction, no enrichment and the hot
/// idle; `None` when the engine is warm (the lane would be the estimate).
#[inline(always)]
fn engine_thermal_lane(s: &Step) -> Option<f64> {
    let (v, d, w, base) = (s.v, s.d, s.warmth, s.base);
    // The lane's inputs differ from the estimate's only in these three.
    if w.viscosity == super::base::HOT_VISCOSITY
        && w.enrichment == 1.0
        && w.idle_hot_rad_s == w.idle_rad_s
    {
        return None;
    }
    let xi = ChainInputs {
        friction: d.hot_friction,
        fuel_per_indicated: d.inv_indicated_efficiency,
        idle_rad_s: w.idle_hot_rad_s,
        ..*base
    };
    // Idle speed is the lane's only input to the gearbox and converter: once the coolant is
    // past fast idle the two idles agree, the estimate's brake power and engine speed hold, and
    // only the engine is run again (bit for bit the same as the whole chain).
    let lane_fuel_w = if xi.idle_rad_s == base.idle_rad_s {
        engine(
            &v.engine,
            s.out.brake_w,
            s.out.engine_speed_rad_s,
            &xi.friction,
            xi.fuel_per_indicated,
            s.ctx.pedal_closed,
        )
        .fuel_w
    } else {
        chain(v, s.conv, s.ctx, &xi).engine.fuel_w
    };
    Some(s.fuel_gps - lane_fuel_w * d.gps_per_w)
}

/// The fuel a cold transmission adds (g/s): the step with warm oil, in the gear and lock-up
/// of the warm-oil schedule; `None` when those are the estimate's.
#[inline(always)]
fn transmission_thermal_lane(s: &Step) -> Option<f64> {
    let (v, base, ctx) = (s.v, s.base, s.ctx);
    let xi = ChainInputs {
        trans_oil_c: v.thermal.trans_hot_c,
        ..*base
    };
    // In the estimate's gear (measured, or the hot schedule agrees) only the lock-up changes:
    // warm oil closes it at its nominal speed.
    let ci = if s.gear_measured || s.hot_gear == ctx.gear {
        ChainContext {
            // With warm oil (cold fraction 0) the estimate's lock-up is already warm oil's.
            locked: if s.warmth.trans_cold == 0.0 {
                ctx.locked
            } else {
                s.contexts.locked(ctx.gear, 0.0)
            },
            ..*ctx
        }
    } else {
        s.contexts.at(s.hot_gear, 0.0)
    };
    // The lane differs from the estimate only in oil temperature, gear and lock-up.
    if xi.trans_oil_c == base.trans_oil_c && ci.gear == ctx.gear && ci.locked == ctx.locked {
        return None;
    }
    Some(s.fuel_gps - chain(v, s.conv, &ci, &xi).engine.fuel_w * s.d.gps_per_w)
}
