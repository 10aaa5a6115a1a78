//! Accessory loads on the crankshaft: the alternator always, the A/C compressor while its
//! clutch is engaged (the `air_conditioning` effect).

use crate::model::effects::AirConditioningEffect;

/// A/C compressor mechanical load with the clutch engaged,
/// P_ac = P_rated·max(0, 1 + k·(θ_amb − 25 °C)) (W).
pub fn ac_compressor_w(ac: &AirConditioningEffect, ambient_c: f64) -> f64 {
    ac.compressor_kw * 1000.0 * (1.0 + ac.per_c * (ambient_c - 25.0)).max(0.0)
}

/// Is the compressor clutch engaged? The measured clutch signal if there is one; otherwise
/// assumed on at and above the configured ambient.
pub fn ac_engaged(ac: &AirConditioningEffect, clutch: Option<bool>, ambient_c: f64) -> bool {
    clutch.unwrap_or(ambient_c >= ac.assumed_on_above_c)
}
