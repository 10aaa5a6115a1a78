//! The one unit table: every unit a CSV column map or a CAN signal (its DBC unit, or the
//! config's `unit =`) may name, converted to the canonical unit of each input as
//! (scale, offset), canonical = raw·scale + offset. The CSV reader and the CAN map compiler both
//! ask here, so a unit one of them takes the other takes too (they had drifted: CAN took "°C",
//! CSV did not).

use crate::signals::channel::Channel;

/// A unit as the table spells it: trimmed, lower case, without `°`, spaces and underscores,
/// `µ` as `u`.
pub fn norm_unit(u: &str) -> String {
    u.trim()
        .to_ascii_lowercase()
        .replace(['°', ' ', '_'], "")
        .replace("µ", "u")
}

/// Conversion (scale, offset) from `unit` to the canonical unit of `ch`; `density` (kg/L)
/// converts volumetric fuel rates.
pub fn unit_conversion(ch: Channel, unit: &str, density: f64) -> Option<(f64, f64)> {
    let u = norm_unit(unit);
    let u = u.as_str();
    let id = Some((1.0, 0.0));
    match ch {
        Channel::Speed => match u {
            "kph" | "km/h" | "kmh" | "km/hr" => id,
            "mph" => Some((1.609_344, 0.0)),
            "m/s" | "mps" => Some((3.6, 0.0)),
            _ => None,
        },
        Channel::EngineRpm => match u {
            "rpm" | "1/min" | "min-1" | "r/min" => id,
            "rad/s" => Some((30.0 / std::f64::consts::PI, 0.0)),
            _ => None,
        },
        Channel::Pedal | Channel::Grade => match u {
            "%" | "pct" | "percent" => id,
            "ratio" | "" => (u == "ratio").then_some((100.0, 0.0)),
            _ => None,
        },
        Channel::Gear | Channel::AcOn => match u {
            "" | "-" => id,
            _ => None,
        },
        Channel::EngineTorque => match u {
            "nm" | "n.m" | "n·m" | "n-m" => id,
            "lbft" | "lb-ft" | "lbf.ft" => Some((1.355_818, 0.0)),
            _ => None,
        },
        Channel::Coolant
        | Channel::Oil
        | Channel::TransOil
        | Channel::Catalyst
        | Channel::Ambient => temp_conversion(u),
        Channel::Baro => match u {
            "kpa" => id,
            "pa" => Some((1e-3, 0.0)),
            "hpa" | "mbar" => Some((0.1, 0.0)),
            "bar" => Some((100.0, 0.0)),
            "psi" => Some((6.894_757, 0.0)),
            "inhg" => Some((3.386_39, 0.0)),
            _ => None,
        },
        Channel::Elevation => match u {
            "m" | "meter" | "meters" | "metre" | "metres" => id,
            "ft" | "feet" => Some((0.3048, 0.0)),
            _ => None,
        },
        Channel::FuelRate => match u {
            "g/s" | "gps" => id,
            "kg/h" => Some((1.0 / 3.6, 0.0)),
            "g/h" => Some((1.0 / 3600.0, 0.0)),
            _ => volume_rate_ml_s(u).map(|k| (k * density, 0.0)),
        },
    }
}

/// (scale, offset) from a temperature unit (C, F, K in their spellings) to °C.
pub fn temp_conversion(u: &str) -> Option<(f64, f64)> {
    match u {
        "c" | "degc" | "celsius" => Some((1.0, 0.0)),
        "f" | "degf" | "fahrenheit" => Some((5.0 / 9.0, -32.0 * 5.0 / 9.0)),
        "k" | "kelvin" => Some((1.0, -273.15)),
        _ => None,
    }
}

/// mL/s per unit of a volume flow rate.
pub fn volume_rate_ml_s(u: &str) -> Option<f64> {
    match u {
        "ml/s" | "cm3/s" | "ccps" | "cc/s" => Some(1.0),
        "ul/s" | "microliter/s" => Some(1e-3),
        "l/h" => Some(1000.0 / 3600.0),
        "l/min" => Some(1000.0 / 60.0),
        "ml/min" => Some(1.0 / 60.0),
        "ml/h" => Some(1.0 / 3600.0),
        "gal/h" => Some(3_785.411_784 / 3600.0),
        _ => None,
    }
}

/// mL per unit of a volume.
pub fn volume_ml(u: &str) -> Option<f64> {
    match u {
        "ml" | "cm3" | "cc" => Some(1.0),
        "ul" | "microliter" | "microlitre" => Some(1e-3),
        "l" | "liter" | "litre" => Some(1000.0),
        "gal" => Some(3_785.411_784),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CSV reader and the CAN map take the same units: "°C" (which CSV refused), degF,
    /// mbar, lb-ft, L/h.
    #[test]
    fn one_table_for_csv_and_can() {
        for (ch, unit, x, want) in [
            (Channel::Coolant, "°C", 90.0, 90.0),
            (Channel::Coolant, "degF", 212.0, 100.0),
            (Channel::Baro, "mbar", 1013.0, 101.3),
            (Channel::EngineTorque, "lb-ft", 100.0, 135.5818),
            (Channel::FuelRate, "L/h", 3.6, 0.745),
            (Channel::Speed, "mph", 60.0, 96.56064),
        ] {
            let (k, o) = unit_conversion(ch, unit, 0.745).unwrap();
            assert!((x * k + o - want).abs() < 1e-9, "{unit}: {}", x * k + o);
        }
        assert!(unit_conversion(Channel::Speed, "furlong/fortnight", 0.745).is_none());
    }
}
