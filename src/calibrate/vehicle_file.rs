//! Writes a calibrated vehicle file that keeps the original's comments: each fitted value is
//! replaced in the original text, on the line where its key is, and the line's comment says
//! when it was fitted and what it was; a header block says on what the fit was made and with
//! what figures. Where the original text cannot be edited that way (a key in an inline table,
//! say), the vehicle is written whole by [`Vehicle::to_toml`] under the same header, and the
//! per-line comments are lost.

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
    if x == 0.0 || !x.is_finite() {
        return "0.0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    let decimals = (digits as i32 - 1 - mag).max(0) as usize;
    let mut s = format!("{x:.decimals$}");
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.push('0');
        }
    } else {
        s.push_str(".0");
    }
    s
}

/// Edits `original` line by line. Fails (with the key) where a key is not found as a plain
/// `key = number` line in its table.
pub fn edit_text(original: &str, changes: &[Change], date: &str) -> Result<String, String> {
    let mut found = vec![false; changes.len()];
    let mut table = String::new();
    let mut out = Vec::new();
    for line in strip_header(original).lines() {
        let t = line.trim_start();
        if t.starts_with('[') {
            if let Some(end) = t.find(']') {
                table = t[1..end].trim().trim_matches('[').trim().to_string();
            }
            out.push(line.to_string());
            continue;
        }
        let Some(eq) = line.find('=').filter(|_| !t.starts_with('#')) else {
            out.push(line.to_string());
            continue;
        };
        let key = line[..eq].trim();
        let path = if table.is_empty() {
            key.to_string()
        } else {
            format!("{table}.{key}")
        };
        let Some(i) = changes.iter().position(|c| c.key == path) else {
            out.push(line.to_string());
            continue;
        };
        let rest = &line[eq + 1..];
        let (value_part, comment) = match rest.find('#') {
            Some(h) => (&rest[..h], Some(rest[h + 1..].trim())),
            None => (rest, None),
        };
        if value_part.trim().parse::<f64>().is_err() {
            return Err(format!("`{path}` is not a plain number in the file"));
        }
        let c = &changes[i];
        let lead = &value_part[..value_part.len() - value_part.trim_start().len()];
        let value = format_value(c.new, 6);
        // Keep the comment column where it was when the new value fits.
        let width = value_part.len().saturating_sub(lead.len());
        let note = format!("calibrated {date} (was {})", format_value(c.old, 6));
        let comment = match comment {
            Some(cm) if !cm.is_empty() => format!("# {note}; {}", strip_note(cm)),
            _ => format!("# {note}"),
        };
        let padded = if value.len() < width {
            format!("{value:<width$}")
        } else {
            format!("{value} ")
        };
        out.push(format!("{}={lead}{padded}{comment}", &line[..eq]));
        found[i] = true;
    }
    if let Some(i) = found.iter().position(|f| !f) {
        return Err(format!(
            "`{}` is not on a line of its own in the file",
            changes[i].key
        ));
    }
    let mut s = out.join("\n");
    s.push('\n');
    Ok(s)
}

/// A comment without an earlier calibration note.
fn strip_note(comment: &str) -> &str {
    if comment.starts_with("calibrated ") {
        comment.split_once("; ").map_or("", |(_, rest)| rest)
    } else {
        comment
    }
}

/// The text without an earlier header block.
fn strip_header(text: &str) -> String {
    let mut out = Vec::new();
    let mut inside = false;
    for line in text.lines() {
        if line.starts_with(HEADER_START) {
            inside = true;
            continue;
        }
        if inside {
            if line.starts_with(HEADER_END) {
                inside = false;
            }
            continue;
        }
        out.push(line);
    }
    out.join("\n")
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
    let mut block = vec![format!("{HEADER_START}, {date} ---")];
    block.extend(header.iter().map(|h| {
        if h.is_empty() {
            "#".to_string()
        } else {
            format!("# {h}")
        }
    }));
    block.push(format!("{HEADER_END} ---"));
    let block = block.join("\n") + "\n";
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
