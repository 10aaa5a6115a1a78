//! Four lumped thermal nodes, each C·dθ/dt = heat in − heat out, integrated by explicit Euler
//! with every exchange applied with opposite signs to both of its nodes (so the network
//! conserves energy exactly, step by step).
//!
//! - Block/coolant, C_e: gains the coolant share of the combustion waste heat and the block
//!   share of friction; exchanges with engine oil and transmission oil; loses
//!   Q_rad = x_th·(UA_r + UA_v·v)·(θ_e − θ_amb) through the radiator, where the thermostat
//!   opening x_th rises linearly from θ_open to θ_full, and UA_e·(θ_e − θ_amb) to ambient.
//! - Engine oil, C_o: gains the oil share of friction; exchanges UA_oc·(θ_o − θ_e) with the
//!   block.
//! - Catalyst, C_c: gains ε·ṁ_x·c_p·(θ_gas − θ_c) from the exhaust, with ṁ_x = ṁ_f·(1 + AFR)
//!   and θ_gas = θ_amb + Q_x/(ṁ_x·c_p), Q_x the exhaust share of waste heat; loses
//!   UA_c·(θ_c − θ_amb).
//! - Transmission oil, C_t: gains the converter and gearbox losses; exchanges
//!   UA_tc·(θ_t − θ_e) through the cooler; loses (UA_t + UA_tv·v)·(θ_t − θ_amb).

use crate::model::params::Thermal;

/// Temperatures of the four nodes (°C): the thermal state, kept apart from the parameters.
/// (`Default`, every node at 0 °C, is a slot to be filled, not a state to start from: see
/// [`ThermalState::uniform`].)
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ThermalState {
    pub coolant_c: f64,
    pub oil_c: f64,
    pub catalyst_c: f64,
    pub trans_oil_c: f64,
}

impl ThermalState {
    /// Every node at one temperature (a soaked vehicle).
    pub fn uniform(temp_c: f64) -> Self {
        ThermalState {
            coolant_c: temp_c,
            oil_c: temp_c,
            catalyst_c: temp_c,
            trans_oil_c: temp_c,
        }
    }

    /// Heat stored above 0 °C, Σ C_i·θ_i (J); differences of it are what the energy balance
    /// checks.
    pub fn stored_heat_j(&self, p: &Thermal) -> f64 {
        p.engine_capacitance_j_per_k * self.coolant_c
            + p.oil_capacitance_j_per_k * self.oil_c
            + p.catalyst_capacitance_j_per_k * self.catalyst_c
            + p.trans_capacitance_j_per_k * self.trans_oil_c
    }

    /// Soak cooling while parked for `parked_s` seconds at `ambient_c`: each node decays towards
    /// ambient, θ(t) = θ_amb + (θ₀ − θ_amb)·exp(−t/τ), with τ = C/UA to ambient (the engine oil
    /// follows the block, which it sits in).
    pub fn soak(&self, p: &Thermal, ambient_c: f64, parked_s: f64) -> ThermalState {
        let decay = |t0: f64, c: f64, ua: f64| {
            if ua <= 0.0 {
                t0
            } else {
                ambient_c + (t0 - ambient_c) * (-parked_s.max(0.0) * ua / c).exp()
            }
        };
        let engine_tau_ua = p.engine_ua_ambient_w_per_k;
        ThermalState {
            coolant_c: decay(self.coolant_c, p.engine_capacitance_j_per_k, engine_tau_ua),
            oil_c: decay(self.oil_c, p.engine_capacitance_j_per_k, engine_tau_ua),
            catalyst_c: decay(
                self.catalyst_c,
                p.catalyst_capacitance_j_per_k,
                p.catalyst_ua_ambient_w_per_k,
            ),
            trans_oil_c: decay(
                self.trans_oil_c,
                p.trans_capacitance_j_per_k,
                p.trans_ua_ambient_w_per_k,
            ),
        }
    }
}

/// Heat sources of one step (W, and fuel mass flow).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeatSources {
    /// Combustion waste heat, fuel − indicated (W).
    pub waste_w: f64,
    /// Friction power (W).
    pub friction_w: f64,
    /// Fuel mass flow ṁ_f (kg/s).
    pub fuel_kg_s: f64,
    /// Converter plus gearbox losses (W).
    pub driveline_loss_w: f64,
}

/// Heat leaving the vehicle on one step (W): what the energy balance counts as rejected.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeatRejected {
    pub radiator_w: f64,
    pub exhaust_w: f64,
    pub to_ambient_w: f64,
}

impl HeatRejected {
    /// All heat leaving the vehicle (W).
    pub fn total_w(&self) -> f64 {
        self.radiator_w + self.exhaust_w + self.to_ambient_w
    }
}

/// Reciprocals of the network's constants, derived once from its parameters so that the
/// 100 ms step divides by no parameter (a division costs several multiplications).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalReciprocals {
    /// 1/C_e, block and coolant (K/J).
    pub inv_engine_c: f64,
    /// 1/C_o, engine oil (K/J).
    pub inv_oil_c: f64,
    /// 1/C_c, catalyst (K/J).
    pub inv_catalyst_c: f64,
    /// 1/C_t, transmission oil (K/J).
    pub inv_trans_c: f64,
    /// 1/(θ_full − θ_open) (1/K), the thermostat's opening per kelvin.
    pub inv_thermostat_span: f64,
}

impl ThermalReciprocals {
    /// The reciprocals of a network's constants.
    pub fn new(p: &Thermal) -> Self {
        ThermalReciprocals {
            inv_engine_c: 1.0 / p.engine_capacitance_j_per_k,
            inv_oil_c: 1.0 / p.oil_capacitance_j_per_k,
            inv_catalyst_c: 1.0 / p.catalyst_capacitance_j_per_k,
            inv_trans_c: 1.0 / p.trans_capacitance_j_per_k,
            inv_thermostat_span: 1.0 / (p.thermostat_full_c - p.thermostat_open_c),
        }
    }
}

/// Thermostat opening, linear from θ_open (closed) to θ_full (open),
/// x_th = clamp((θ_e − θ_open)/(θ_full − θ_open), 0, 1) (-).
pub fn thermostat_opening(p: &Thermal, r: &ThermalReciprocals, coolant_c: f64) -> f64 {
    ((coolant_c - p.thermostat_open_c) * r.inv_thermostat_span).clamp(0.0, 1.0)
}

/// Advances the nodes by dt (s); returns the new state and the heat rejected. Each node moves
/// by dθ = dt·(heat in − heat out)/C, written with the reciprocals `r` of the capacitances.
/// Always inlined: the estimator calls it once a step, and a call passed its inputs through
/// memory.
#[inline(always)]
pub fn step(
    p: &Thermal,
    r: &ThermalReciprocals,
    s: &ThermalState,
    q: &HeatSources,
    ambient_c: f64,
    speed_mps: f64,
    dt: f64,
) -> (ThermalState, HeatRejected) {
    let v = speed_mps.max(0.0);
    let to_block =
        p.waste_heat_to_coolant * q.waste_w + (1.0 - p.friction_heat_to_oil) * q.friction_w;
    let to_oil = p.friction_heat_to_oil * q.friction_w;
    let exhaust_heat = (1.0 - p.waste_heat_to_coolant) * q.waste_w;

    let oil_to_block = p.oil_ua_coolant_w_per_k * (s.oil_c - s.coolant_c);
    let trans_to_block = p.trans_ua_coolant_w_per_k * (s.trans_oil_c - s.coolant_c);
    let radiator = thermostat_opening(p, r, s.coolant_c)
        * (p.radiator_ua_w_per_k + p.radiator_ua_per_mps * v)
        * (s.coolant_c - ambient_c);
    let block_amb = p.engine_ua_ambient_w_per_k * (s.coolant_c - ambient_c);

    let flow_cp = q.fuel_kg_s.max(0.0) * (1.0 + p.air_fuel_ratio) * p.exhaust_cp_j_per_kg_k;
    // ε·ṁ_x·c_p·(θ_gas − θ_c) with θ_gas = θ_amb + Q_x/(ṁ_x·c_p), multiplied out to
    // ε·(Q_x + ṁ_x·c_p·(θ_amb − θ_c)) so the step does not divide by the flow.
    let to_cat = if flow_cp > 0.0 {
        p.catalyst_effectiveness * (exhaust_heat + flow_cp * (ambient_c - s.catalyst_c))
    } else {
        0.0
    };
    let cat_amb = p.catalyst_ua_ambient_w_per_k * (s.catalyst_c - ambient_c);
    let trans_amb =
        (p.trans_ua_ambient_w_per_k + p.trans_ua_per_mps * v) * (s.trans_oil_c - ambient_c);

    let next = ThermalState {
        coolant_c: s.coolant_c
            + dt * (to_block + oil_to_block + trans_to_block - radiator - block_amb)
                * r.inv_engine_c,
        oil_c: s.oil_c + dt * (to_oil - oil_to_block) * r.inv_oil_c,
        catalyst_c: s.catalyst_c + dt * (to_cat - cat_amb) * r.inv_catalyst_c,
        trans_oil_c: s.trans_oil_c
            + dt * (q.driveline_loss_w - trans_to_block - trans_amb) * r.inv_trans_c,
    };
    (
        next,
        HeatRejected {
            radiator_w: radiator,
            exhaust_w: exhaust_heat - to_cat,
            to_ambient_w: block_amb + cat_amb + trans_amb,
        },
    )
}
