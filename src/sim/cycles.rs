//! Drive cycles: the EPA schedules shipped in the binary (from `data/cycles/`), speed traces
//! from CSV, and concatenation.

use std::path::Path;

/// A speed trace to follow.
#[derive(Debug, Clone, PartialEq)]
pub struct Cycle {
    /// Name for messages ("udds+us06", a file name).
    pub name: String,
    /// Sample times, strictly increasing, starting at 0 (s).
    pub time_s: Vec<f64>,
    /// Target speeds (m/s).
    pub speed_mps: Vec<f64>,
}

/// Names of the cycles in the binary.
pub const BUILTIN: [&str; 4] = ["udds", "us06", "hwfet", "sc03"];

fn builtin_text(name: &str) -> Option<&'static str> {
    match name {
        "udds" => Some(include_str!("../../data/cycles/udds.csv")),
        "us06" => Some(include_str!("../../data/cycles/us06.csv")),
        "hwfet" => Some(include_str!("../../data/cycles/hwfet.csv")),
        "sc03" => Some(include_str!("../../data/cycles/sc03.csv")),
        _ => None,
    }
}

impl Cycle {
    /// A built-in cycle by name (case-insensitive), or a speed-trace CSV file by path.
    pub fn named(name: &str) -> Result<Cycle, String> {
        let lower = name.to_ascii_lowercase();
        if let Some(text) = builtin_text(&lower) {
            return Cycle::parse(text, &lower);
        }
        let path = Path::new(name);
        if path.exists() {
            let text = crate::limits::read_to_string_capped(
                path,
                crate::limits::MAX_CYCLE_BYTES,
                "speed trace",
            )
            .map_err(|e| format!("cannot read cycle {name}: {e}"))?;
            return Cycle::parse(&text, name);
        }
        Err(format!(
            "unknown cycle `{name}`: use one of {} or the path of a speed-trace CSV (time_s and speed_kph, speed_mph or speed_mps columns)",
            BUILTIN.join(", ")
        ))
    }

    /// Parses a speed trace: FASTSim's `cycSecs,cycMps`, or `time_s` with `speed_kph`,
    /// `speed_mph` or `speed_mps`.
    pub fn parse(text: &str, name: &str) -> Result<Cycle, String> {
        let mut lines = text.lines().enumerate();
        let (_, header) = lines.next().ok_or_else(|| format!("cycle {name}: empty"))?;
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let find = |n: &str| cols.iter().position(|c| *c == n);
        let t_idx = find("cycSecs")
            .or_else(|| find("time_s"))
            .ok_or_else(|| format!("cycle {name}: no time column (cycSecs or time_s)"))?;
        let (v_idx, scale) = if let Some(i) = find("cycMps").or_else(|| find("speed_mps")) {
            (i, 1.0)
        } else if let Some(i) = find("speed_kph") {
            (i, 1.0 / 3.6)
        } else if let Some(i) = find("speed_mph") {
            (i, 0.447_04)
        } else {
            return Err(format!(
                "cycle {name}: no speed column (cycMps, speed_mps, speed_kph or speed_mph)"
            ));
        };
        let mut c = Cycle {
            name: name.to_string(),
            time_s: vec![],
            speed_mps: vec![],
        };
        // The line number of each sample, for messages.
        let mut lines_used: Vec<usize> = Vec::new();
        for (i, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let num = |j: usize| {
                f.get(j)
                    .and_then(|s| s.parse::<f64>().ok())
                    .filter(|x| x.is_finite())
            };
            let (Some(t), Some(v)) = (num(t_idx), num(v_idx)) else {
                return Err(format!(
                    "cycle {name}, line {}: expected numbers in the time and speed columns",
                    i + 1
                ));
            };
            if c.time_s.last().is_some_and(|&t0| t <= t0) {
                return Err(format!(
                    "cycle {name}, line {}: time {t} does not increase",
                    i + 1
                ));
            }
            if !(0.0..=100.0).contains(&(v * scale)) {
                return Err(format!(
                    "cycle {name}, line {}: speed {v} out of range",
                    i + 1
                ));
            }
            c.time_s.push(t);
            c.speed_mps.push(v * scale);
            lines_used.push(i + 1);
        }
        if c.time_s.len() < 2 {
            return Err(format!("cycle {name}: needs at least two samples"));
        }
        let t0 = c.time_s[0];
        crate::limits::check_span(
            &format!("cycle {name}"),
            t0,
            c.time_s.last().copied().unwrap_or(t0),
        )?;
        c.time_s.iter_mut().for_each(|t| *t -= t0);
        // Two far-off times a hair apart can round to one after the shift (found by
        // tests/fuzz.rs: -1.9e19 then 11 and 12); the times must still increase.
        if let Some(i) = c.time_s.windows(2).position(|w| w[1] <= w[0]) {
            return Err(format!(
                "cycle {name}, line {}: time {} s after the first sample cannot be told apart from the one before; start the times near 0",
                lines_used[i + 1],
                c.time_s[i + 1]
            ));
        }
        Ok(c)
    }

    /// Concatenates cycles end to end, each starting one sample interval after the last ends.
    pub fn concat(parts: &[Cycle]) -> Cycle {
        let mut out = Cycle {
            name: parts
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join("+"),
            time_s: vec![],
            speed_mps: vec![],
        };
        for c in parts {
            let offset = out.time_s.last().map_or(0.0, |t| t + 1.0);
            out.time_s.extend(c.time_s.iter().map(|t| t + offset));
            out.speed_mps.extend(&c.speed_mps);
        }
        out
    }

    /// Duration (s).
    pub fn duration_s(&self) -> f64 {
        *self.time_s.last().unwrap_or(&0.0)
    }

    /// Target speed at time t by linear interpolation (m/s); zero outside the trace.
    pub fn speed_at(&self, t: f64) -> f64 {
        if t <= 0.0 || t > self.duration_s() {
            return if t <= 0.0 { self.speed_mps[0] } else { 0.0 };
        }
        let i = self.time_s.partition_point(|&x| x <= t).max(1);
        let (ta, tb) = (
            self.time_s[i - 1],
            self.time_s[i.min(self.time_s.len() - 1)],
        );
        let (va, vb) = (
            self.speed_mps[i - 1],
            self.speed_mps[i.min(self.speed_mps.len() - 1)],
        );
        if tb > ta {
            va + (vb - va) * (t - ta) / (tb - ta)
        } else {
            va
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Far-off times that would merge after the shift to 0 (found by tests/fuzz.rs) are
    /// refused; the span limit now catches them before the merge check does.
    #[test]
    fn times_that_merge_after_the_shift_are_refused() {
        let e = Cycle::parse(
            "time_s,speed_mph\n-19223372036854775808,0\n11,2.5\n12,5\n",
            "x",
        )
        .unwrap_err();
        assert!(e.starts_with("cycle x: the times run from "), "{e}");
        assert!(Cycle::parse("time_s,speed_mph\n-5,0\n11,2.5\n12,5\n", "x").is_ok());
    }

    #[test]
    fn builtins_have_their_published_lengths() {
        let udds = Cycle::named("udds").unwrap();
        assert_eq!(udds.duration_s(), 1369.0);
        let dist: f64 = udds.speed_mps.iter().sum();
        assert!((dist / 1609.344 - 7.45).abs() < 0.05, "{}", dist / 1609.344);
        let sc03 = Cycle::named("SC03").unwrap();
        assert_eq!(sc03.duration_s(), 600.0);
        let both = Cycle::concat(&[udds.clone(), udds]);
        assert_eq!(both.duration_s(), 2739.0);
        assert!(Cycle::named("nope").unwrap_err().contains("udds"));
    }
}
