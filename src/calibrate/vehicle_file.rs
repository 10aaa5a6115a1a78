//! Writes a calibrated vehicle file that keeps the original's comments: each fitted value is
//! replaced in the original text (by [`crate::model::vehicle_edit`], the editor `diagnose`
//! shares), on the line where its key is, and the line's comment says when it was fitted and
//! what it was; a header block says on what the fit was made and with
//! what figures. Where the original text cannot be edited that way (an element of an array,
//! say), the vehicle is written whole by [`Vehicle::to_toml`] under the same header, and the
//! per-line comments are lost.

use crate::model::vehicle_edit::{self, Edit, NewValue};
use crate::model::Vehicle;

/// First line of the header block `calibrate` writes; a later calibration replaces the block.
pub const HEADER_START: &str = "# --- fueltwin calibrate";
/// Last line of the header block.
pub const HEADER_END: &str = "# --- end of calibration note";

/// One value to change.
#[derive(Debug, Clone, PartialEq)]
pub struct Change {
    /// Dotted path of the key (`engine.indicated_efficiency`).
    pub key: String,
    /// Value in the original file.
    pub old: f64,
    /// Fitted value.
    pub new: f64,
}

/// How the file was written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Written {
    /// The original text, edited line by line: comments kept.
    Edited,
    /// The whole vehicle serialised anew: the original comments are lost.
    Serialised,
}

/// `x` to `digits` significant digits, always with a decimal point (a TOML float).
pub fn format_value(x: f64, digits: usize) -> String {
    vehicle_edit::format_number(x, digits)
}

/// Edits `original` in place (through the editor `diagnose --write-vehicle` uses too): each
/// changed key gets its new value and a `calibrated DATE (was OLD)` note in front of its own
/// comment; every other line is kept as written. Fails (with the key) where a key cannot be
/// edited in place (an element of an array, say).
pub fn edit_text(original: &str, changes: &[Change], date: &str) -> Result<String, String> {
    let edits: Vec<Edit> = changes
        .iter()
        .map(|c| Edit {
            key: c.key.clone(),
            value: NewValue::Number(c.new),
            note: format!("calibrated {date} (was {})", format_value(c.old, 6)),
        })
        .collect();
    vehicle_edit::apply(&strip_header(original), &edits)
}

/// The text without an earlier header block.
fn strip_header(text: &str) -> String {
    vehicle_edit::strip_block(text, HEADER_START, HEADER_END)
}

/// The calibrated vehicle file: `original` edited where possible, checked by parsing it back
/// against `fitted`; otherwise `fitted` serialised. `header` lines become the comment block
/// at the top.
pub fn write_text(
    original: Option<&str>,
    fitted: &Vehicle,
    changes: &[Change],
    header: &[String],
    date: &str,
) -> (String, Written) {
    let block = vehicle_edit::comment_block(
        &format!("{HEADER_START}, {date} ---"),
        header,
        &format!("{HEADER_END} ---"),
    );
    if let Some(text) = original {
        if let Ok(edited) = edit_text(text, changes, date) {
            let whole = format!("{block}{edited}");
            if agrees(&whole, fitted, changes) {
                return (whole, Written::Edited);
            }
        }
    }
    (
        format!(
            "{block}# (written whole by fueltwin: the original file's comments could not be kept)\n{}",
            fitted.to_toml()
        ),
        Written::Serialised,
    )
}

/// Whether `text` parses to `fitted` (changed keys within their printed rounding).
fn agrees(text: &str, fitted: &Vehicle, changes: &[Change]) -> bool {
    let Ok(mut v) = Vehicle::from_toml(text, "(calibrated)") else {
        return false;
    };
    for c in changes {
        let Some(x) = v.param(&c.key) else {
            return false;
        };
        if (x - c.new).abs() > 1e-5 * c.new.abs().max(1e-12) {
            return false;
        }
        if let Some(exact) = fitted.param(&c.key) {
            if v.set_param(&c.key, exact).is_err() {
                return false;
            }
        }
    }
    v == *fitted
}

#[cfg(test)]
mod tests {
    use super::*;

    const FUSION: &str = include_str!("../../config/vehicles/ford-fusion-2011.toml");

    #[test]
    fn formats_values() {
        assert_eq!(format_value(0.41234567, 6), "0.412346");
        assert_eq!(format_value(512.0, 6), "512.0");
        assert_eq!(format_value(1234567.0, 6), "1234567.0");
        assert_eq!(format_value(-0.00008, 6), "-0.00008");
    }

    #[test]
    fn keeps_comments_and_replaces_values() {
        let v = Vehicle::from_toml(FUSION, "f").unwrap();
        let mut fitted = v.clone();
        fitted
            .set_param("engine.indicated_efficiency", 0.38123456)
            .unwrap();
        fitted.set_param("body.rolling_resistance", 0.0081).unwrap();
        let changes = vec![
            Change {
                key: "engine.indicated_efficiency".into(),
                old: 0.36,
                new: 0.38123456,
            },
            Change {
                key: "body.rolling_resistance".into(),
                old: 0.007,
                new: 0.0081,
            },
        ];
        let (text, how) = write_text(
            Some(FUSION),
            &fitted,
            &changes,
            &["fitted on a.csv".into()],
            "2030-01-02",
        );
        assert_eq!(how, Written::Edited);
        assert!(text.starts_with(HEADER_START), "{text}");
        assert!(text.contains("# fitted on a.csv"));
        let line = text
            .lines()
            .find(|l| l.starts_with("indicated_efficiency"))
            .unwrap();
        assert!(line.contains("0.381235"), "{line}");
        assert!(line.contains("calibrated 2030-01-02 (was 0.36)"), "{line}");
        assert!(line.contains("tuned to FASTSim"), "{line}");
        // The original comments elsewhere are still there.
        assert!(text.contains("# FASTSim 2012_Ford_Fusion.yaml"));
        let back = Vehicle::from_toml(&text, "back").unwrap();
        assert!((back.engine.indicated_efficiency - 0.381235).abs() < 1e-9);
        // A second calibration replaces the header and the notes rather than piling them up.
        let (again, _) = write_text(Some(&text), &fitted, &changes, &[], "2030-02-03");
        assert_eq!(again.matches(HEADER_START).count(), 1);
        let line = again
            .lines()
            .find(|l| l.starts_with("indicated_efficiency"))
            .unwrap();
        assert_eq!(line.matches("calibrated").count(), 1, "{line}");
    }

    #[test]
    fn falls_back_to_serialising() {
        let v = Vehicle::from_toml(FUSION, "f").unwrap();
        let mut fitted = v.clone();
        fitted.set_param("driveline.gear_ratios.2", 1.9).unwrap();
        let changes = vec![Change {
            key: "driveline.gear_ratios.2".into(),
            old: 1.91,
            new: 1.9,
        }];
        let (text, how) = write_text(Some(FUSION), &fitted, &changes, &[], "2030-01-02");
        assert_eq!(how, Written::Serialised);
        assert_eq!(Vehicle::from_toml(&text, "back").unwrap(), fitted);
    }
}
