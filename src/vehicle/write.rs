//! Writes a completed vehicle as a vehicle file in which every value carries its source as a
//! comment, the way the shipped vehicle files are written.

use toml_edit::{DocumentMut, Item, Table};

use crate::model::params::Vehicle;
use crate::vehicle::facts::Provenance;

/// The vehicle file of `vehicle`: a header naming `origin`, then every key with the comment of
/// its provenance (`# estimate: …` where no source gave it). Keys whose value is NaN (left out
/// because a coast-down replaces them) are not written.
pub fn commented_toml(vehicle: &Vehicle, provenance: &Provenance, origin: &str) -> String {
    let text = toml::to_string(vehicle).unwrap_or_default();
    let mut doc: DocumentMut = match text.parse() {
        Ok(d) => d,
        Err(_) => return text,
    };
    annotate(doc.as_table_mut(), "", provenance);
    restore_sourced_zeros(&mut doc, vehicle, provenance);
    let mut head = String::new();
    for line in origin.lines() {
        head.push_str(&format!("# {line}\n"));
    }
    head.push_str(
        "# Every value names its source; \"estimate\" marks a stated default that no source gave,\n\
         # for `fueltwin calibrate` to replace with a fit to measured tests.\n",
    );
    format!("{head}{doc}")
}

/// Puts each key's source after its value, recursing into tables; drops NaN values.
fn annotate(table: &mut Table, prefix: &str, provenance: &Provenance) {
    let keys: Vec<String> = table.iter().map(|(k, _)| k.to_string()).collect();
    for key in keys {
        let dotted = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        let Some(item) = table.get_mut(&key) else {
            continue;
        };
        match item {
            Item::Table(t) => annotate(t, &dotted, provenance),
            Item::Value(v) => {
                if v.as_float().is_some_and(f64::is_nan) {
                    table.remove(&key);
                    continue;
                }
                let source = provenance
                    .get(&dotted)
                    .unwrap_or("as the base vehicle (Fusion); estimate");
                v.decor_mut().set_suffix(format!("  # {source}"));
            }
            _ => {}
        }
    }
}

/// Writes the keys that serialising left out because they are zero (an optional term that is
/// off, such as `engine.manifold_bar_per_imep` of an Atkinson engine from `vehicle new
/// --atkinson`) but that have a source: the file then says the term is off and why, where it
/// would have held no trace of it. Reading the file back gives the same zero.
fn restore_sourced_zeros(doc: &mut DocumentMut, vehicle: &Vehicle, provenance: &Provenance) {
    for (path, source) in &provenance.0 {
        let Some((parent, key)) = path.rsplit_once('.') else {
            continue;
        };
        let Some(value) = vehicle.param(path).filter(|v| *v == 0.0) else {
            continue;
        };
        let Some(table) = table_at(doc.as_table_mut(), parent) else {
            continue;
        };
        if table.contains_key(key) {
            continue;
        }
        let mut v = toml_edit::Value::from(value);
        v.decor_mut().set_suffix(format!("  # {source}"));
        table.insert(key, Item::Value(v));
    }
}

/// The table at dotted `path` below `t`, if there is one.
fn table_at<'a>(mut t: &'a mut Table, path: &str) -> Option<&'a mut Table> {
    for part in path.split('.') {
        t = t.get_mut(part)?.as_table_mut()?;
    }
    Some(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::{Coastdown, EngineKind, TransmissionKind};
    use crate::vehicle::defaults::complete;
    use crate::vehicle::facts::{Facts, Sourced};

    fn facts(kind: TransmissionKind, engine: EngineKind, coastdown: bool) -> Facts {
        Facts {
            name: "test car".into(),
            origin: "a test".into(),
            displacement_l: Some(Sourced::new(1.6, "the test")),
            transmission: Some(Sourced::new(kind, "the test")),
            engine_kind: Some(Sourced::new(engine, "the test")),
            gears: Some(Sourced::new(6, "the test")),
            coastdown: coastdown.then(|| {
                Sourced::new(
                    Coastdown {
                        a_n: 130.0,
                        b_n_s_per_m: 2.0,
                        c_n_s2_per_m2: 0.42,
                        reference_density_kg_m3: 1.17,
                    },
                    "the test's coast-down",
                )
            }),
            ..Facts::default()
        }
    }

    /// Every combination the importers make is written, parsed back as a valid vehicle with
    /// the same values, and names a source on every value line.
    #[test]
    fn completed_vehicles_round_trip_through_their_file() {
        for kind in [
            TransmissionKind::Automatic,
            TransmissionKind::Manual,
            TransmissionKind::DualClutch,
            TransmissionKind::Cvt,
        ] {
            for engine in [EngineKind::Spark, EngineKind::Compression] {
                for cd in [false, true] {
                    let (v, p) = complete(&facts(kind, engine, cd)).unwrap();
                    let text = commented_toml(&v, &p, "made by a test");
                    let back = Vehicle::from_toml(&text, "written")
                        .unwrap_or_else(|e| panic!("{kind:?} {engine:?} {cd}: {e}\n{text}"));
                    assert_eq!(back.driveline.kind, kind);
                    assert_eq!(back.engine.kind, engine);
                    assert_eq!(back.torque_converter.is_some(), kind.has_converter());
                    assert!((back.engine.displacement_l - 1.6).abs() < 1e-12);
                    assert_eq!(text.contains("drag_coefficient"), !cd, "{text}");
                    for line in text.lines().filter(|l| l.contains(" = ")) {
                        assert!(line.contains('#'), "no source on `{line}`");
                    }
                }
            }
        }
    }

    /// An optional term a source turned off (an Atkinson engine's throttled pumping) is written
    /// as its zero with that source, where serialising alone left no trace of it; it reads
    /// back as the same zero, and a key without a source stays out.
    #[test]
    fn a_zero_with_a_source_is_written_with_it() {
        let mut f = facts(TransmissionKind::Automatic, EngineKind::Spark, false);
        f.atkinson = Some(Sourced::new(true, "given: --atkinson"));
        let (v, p) = complete(&f).unwrap();
        assert_eq!(v.engine.manifold_bar_per_imep, 0.0);
        let text = commented_toml(&v, &p, "made by a test");
        let line = text
            .lines()
            .find(|l| l.starts_with("manifold_bar_per_imep"))
            .unwrap_or_else(|| panic!("no manifold_bar_per_imep in\n{text}"));
        assert!(
            line.contains("= 0.0") && line.contains("# given: --atkinson"),
            "{line}"
        );
        let back = Vehicle::from_toml(&text, "written").unwrap();
        assert_eq!(back.engine.manifold_bar_per_imep, 0.0);
        assert!(
            !text.contains("full_load_enrichment")
                || p.get("engine.full_load_enrichment").is_some()
        );
    }

    /// A source with neither displacement nor power cannot size an engine: refused by name.
    #[test]
    fn too_little_is_refused_by_name() {
        let f = Facts {
            name: "bare".into(),
            ..Facts::default()
        };
        let e = complete(&f).unwrap_err().to_string();
        assert!(e.contains("bare") && e.contains("displacement"), "{e}");
    }
}
