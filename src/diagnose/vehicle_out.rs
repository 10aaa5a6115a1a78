//! The vehicle file `diagnose --write-vehicle` writes: the input vehicle file's own text with
//! only what the diagnosis found changed (the effects it added switched on, their fitted
//! parameters set), every comment kept, each changed line saying what was found, when, and what
//! it was. Where diagnose started from (`--baseline`, `--effects`) is an analysis choice, not a
//! change to the vehicle: effects the input had on stay on.

use crate::diagnose::candidates::Candidate;
use crate::diagnose::dataset::Dataset;
use crate::diagnose::fit::refit;
use crate::diagnose::Report;
use crate::model::vehicle_edit::{self, Edit, NewValue, SIGNIFICANT_DIGITS};
use crate::model::{Effect, Vehicle};

/// First line of the header block `diagnose` writes; a later diagnosis replaces the block.
pub const HEADER_START: &str = "# --- fueltwin diagnose";
/// Last line of the header block.
pub const HEADER_END: &str = "# --- end of diagnosis note";

/// The written file and how it was made.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleOut {
    pub text: String,
    /// True when the input's text was edited (its comments kept); false when the vehicle had
    /// to be serialised whole (no input text, or text the editor cannot change in place).
    pub edited: bool,
    /// The vehicle the text describes: the input with what was found.
    pub vehicle: Vehicle,
}

/// The input vehicle with what the diagnosis found: each added effect switched on with its
/// fitted parameters from `found`; everything else (other switches included) from `input`.
pub fn with_found(input: &Vehicle, found: &Vehicle, report: &Report) -> Vehicle {
    let mut v = input.clone();
    for e in added_effects(report) {
        v.effects.set_enabled(e, true);
        for (path, _) in Candidate::parameter_paths(e) {
            if let Some(x) = found.param(path) {
                // The found value was valid in `found`; the same key validates here.
                let _ = v.set_param(path, x);
            }
        }
    }
    v
}

/// The vehicle to write: [`with_found`], and where it has effects on that the diagnosis ran
/// without (it started from `--baseline` or a shorter `--effects` list), the parameters of what
/// was found refitted jointly with those effects on, so that the file replays the trips as well
/// as the diagnosis's own final model did. (A parameter fitted with, say, a hot-engine model
/// absorbs what the engine's thermal effect explains; written next to that effect switched on
/// it would count the same fuel twice.) The second value is true when a refit was made.
pub fn for_writing(
    data: &Dataset,
    input: &Vehicle,
    found: &Vehicle,
    report: &Report,
) -> (Vehicle, bool) {
    let want = with_found(input, found, report);
    if want.effects.active() == found.effects.active() {
        return (want, false);
    }
    let cands: Vec<Candidate> = added_effects(report)
        .into_iter()
        .map(|e| Candidate::for_effect(e, data))
        .collect();
    if cands.iter().all(|c| c.param.is_none()) {
        return (want, false);
    }
    (refit(data, &want, &cands).0, true)
}

/// The effects the report added, in order.
fn added_effects(report: &Report) -> Vec<Effect> {
    report
        .added
        .iter()
        .filter_map(|a| Effect::parse(&a.effect).ok())
        .collect()
}

/// The edits that turn `input` into `with_found(input, found, report)`, each with its note.
pub fn edits(input: &Vehicle, found: &Vehicle, report: &Report, date: &str) -> Vec<Edit> {
    let mut out = Vec::new();
    for e in added_effects(report) {
        if !input.effects.enabled(e) {
            out.push(Edit {
                key: format!("effects.{}.enabled", e.name()),
                value: NewValue::Switch(true),
                note: format!(
                    "diagnosed {date}: {} found, switched on (was off)",
                    e.name()
                ),
            });
        }
        for (path, unit) in Candidate::parameter_paths(e) {
            let (Some(new), old) = (found.param(path), input.param(path)) else {
                continue;
            };
            // A refit that moves a value below its printed digits changes nothing in the file.
            let printed = |x: f64| vehicle_edit::format_number(x, SIGNIFICANT_DIGITS);
            if old.map(printed) == Some(printed(new)) {
                continue;
            }
            let shown = vehicle_edit::format_number(new, 4);
            let was = old.map_or("absent".to_string(), |o| {
                vehicle_edit::format_number(o, SIGNIFICANT_DIGITS)
            });
            out.push(Edit {
                key: path.to_string(),
                value: NewValue::Number(new),
                note: format!(
                    "diagnosed {date}: fitted {shown}{}{unit} (was {was})",
                    if unit.is_empty() { "" } else { " " }
                ),
            });
        }
    }
    out
}

/// Whether `text` parses to `want`, the edited numbers within their printed rounding.
fn agrees(text: &str, want: &Vehicle, edits: &[Edit]) -> bool {
    let Ok(mut v) = Vehicle::from_toml(text, "(diagnosed)") else {
        return false;
    };
    for ed in edits {
        if let NewValue::Number(x) = ed.value {
            let Some(got) = v.param(&ed.key) else {
                return false;
            };
            if (got - x).abs() > 1e-5 * x.abs().max(1e-9) {
                return false;
            }
            if v.set_param(&ed.key, x).is_err() {
                return false;
            }
        }
    }
    v == *want
}

/// The file to write: `original` (the input vehicle file's text, if there is one) with the
/// found changes (switches and parameters of the report's added effects, values from `target`,
/// the vehicle of [`for_writing`]) under a header block of `header` lines; checked by parsing it back. Where the
/// text cannot be edited in place the whole vehicle is serialised under the same header, and
/// the header says the comments were lost.
pub fn write(
    original: Option<&str>,
    input: &Vehicle,
    target: &Vehicle,
    report: &Report,
    header: &[String],
    date: &str,
) -> VehicleOut {
    let mut want = with_found(input, target, report);
    let edits = edits(input, target, report, date);
    // Values left as they were (unchanged to the printed digits) keep the input's exact value.
    for e in added_effects(report) {
        for (path, _) in Candidate::parameter_paths(e) {
            if let Some(old) = input.param(path) {
                if !edits.iter().any(|ed| ed.key == *path) {
                    let _ = want.set_param(path, old);
                }
            }
        }
    }
    let block = vehicle_edit::comment_block(
        &format!("{HEADER_START}, {date} ---"),
        header,
        &format!("{HEADER_END} ---"),
    );
    if let Some(text) = original {
        let body = vehicle_edit::strip_block(text, HEADER_START, HEADER_END);
        if let Ok(edited) = vehicle_edit::apply(&body, &edits) {
            let whole = format!("{block}{edited}");
            if agrees(&whole, &want, &edits) {
                return VehicleOut {
                    text: whole,
                    edited: true,
                    vehicle: want,
                };
            }
        }
    }
    VehicleOut {
        text: format!(
            "{block}# (written whole by fueltwin: the input file's text could not be edited in place, so its comments are not here)\n{}",
            want.to_toml()
        ),
        edited: false,
        vehicle: want,
    }
}

/// The header block's lines: written from which vehicle (`spec`, as the user gave it) and
/// trips, where the diagnosis started (`start`, in words), the gap before and after, what was
/// found, and whether the values were refitted for writing ([`for_writing`]).
pub fn header_lines(
    spec: &str,
    input: &Vehicle,
    files: &[String],
    start: &str,
    r: &Report,
    refitted: bool,
) -> Vec<String> {
    vec![
        format!(
            "Written by `fueltwin diagnose` from {spec} ({}) on {}.",
            input.name,
            files.join(", ")
        ),
        format!(
            "The diagnosis started from {start}; that is an analysis choice, so the switches below are the input file's, with what was found switched on."
        ),
        format!(
            "Rate RMSE {:.4} g/s before, {:.4} g/s after. Effects found: {}.",
            r.baseline_rmse_gps,
            r.final_rmse_gps,
            if r.added.is_empty() {
                "none".to_string()
            } else {
                r.added
                    .iter()
                    .map(|x| x.effect.clone())
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        ),
        if refitted {
            "The fitted values below were refitted with the input file's effects on, as they are written (the report's values are from the diagnosis's own start).".to_string()
        } else {
            "The fitted values below are the report's.".to_string()
        },
        "Lines changed carry a `diagnosed` note; everything else is the input file as written."
            .to_string(),
    ]
}
