//! The HTML report: the error ladder (bars by rate RMSE, the fuel error as a label), a table of
//! every trip, and for the trips with the largest gaps (all of them when there are a handful)
//! measured against predicted before and after and the residual against each candidate's
//! contribution, as inline SVG (no scripts, no network).
//!
//! Plots are decimated to the minimum and maximum of each pixel column, so a spike stays
//! visible and a ten-hour trip costs no more bytes than a ten-minute one. Text widths are
//! estimated generously (no font metrics without a browser) and margins leave room for them;
//! trip names, which can be long paths, go in HTML headings that wrap, not into the SVG.

use crate::diagnose::{Report, TripPlot};

/// Trips plotted in full when there are more than this many: the worst by gap, plus a table
/// of all.
pub const MAX_PLOTTED: usize = 4;

/// Width of every chart (px).
const WIDTH: f64 = 900.0;

const COLORS: [&str; 8] = [
    "#1b6ca8", "#d1495b", "#2e933c", "#edae49", "#6a4c93", "#00798c", "#8d6a9f", "#555555",
];

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Estimated width of `s` in a sans-serif font of `px` pixels: 0.62 em per character is wider
/// than the average of common sans-serif faces (about 0.5 em), so labels laid out with it are
/// not clipped.
fn text_width(s: &str, px: f64) -> f64 {
    0.62 * px * s.chars().count() as f64
}

/// Tick values for an axis over [lo, hi]: about `n` steps of 1, 2 or 5 × 10ᵏ.
fn ticks(lo: f64, hi: f64, n: usize) -> (Vec<f64>, f64) {
    let span = (hi - lo).max(1e-12);
    let raw = span / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    // The round step nearest the raw one on a log scale.
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .min_by(|a, b| (a / raw).ln().abs().total_cmp(&(b / raw).ln().abs()))
        .unwrap_or(mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    // Far from zero relative to the span, f64 cannot resolve the steps: draw no ticks then.
    if last.saturating_sub(first) > 100 {
        return (vec![], step);
    }
    let v = (first..=last).map(|k| k as f64 * step).collect();
    (v, step)
}

/// A tick label with as many decimals as the step needs.
fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// Decimates `y` over `x` to pixel columns: for each column the first point, the minimum and
/// the maximum in the order they occur, so a spike one sample wide is still drawn. Points are
/// `(column, y)`; NaN samples are skipped.
fn decimate(x: &[f64], y: &[f64], px: impl Fn(f64) -> f64) -> Vec<(i64, f64)> {
    let mut out: Vec<(i64, f64)> = Vec::new();
    let mut col: Option<i64> = None;
    let mut bucket: Vec<(usize, f64)> = Vec::with_capacity(3);
    let flush = |bucket: &mut Vec<(usize, f64)>, c: i64, out: &mut Vec<(i64, f64)>| {
        bucket.sort_by_key(|p| p.0);
        bucket.dedup_by_key(|p| p.0);
        out.extend(bucket.iter().map(|p| (c, p.1)));
        bucket.clear();
    };
    let (mut lo, mut hi) = ((0usize, f64::INFINITY), (0usize, f64::NEG_INFINITY));
    for (i, (&xi, &yi)) in x.iter().zip(y).enumerate() {
        if !yi.is_finite() || !xi.is_finite() {
            continue;
        }
        let c = px(xi).round() as i64;
        if col != Some(c) {
            if let Some(prev) = col {
                bucket.push(lo);
                bucket.push(hi);
                flush(&mut bucket, prev, &mut out);
            }
            col = Some(c);
            bucket.push((i, yi));
            lo = (i, yi);
            hi = (i, yi);
        }
        if yi < lo.1 {
            lo = (i, yi);
        }
        if yi > hi.1 {
            hi = (i, yi);
        }
    }
    if let Some(prev) = col {
        bucket.push(lo);
        bucket.push(hi);
        flush(&mut bucket, prev, &mut out);
    }
    out
}

/// A line chart of several series over a common x axis, with tick labels, axis titles with
/// units and a legend above the plot that wraps; nothing drawn outside the SVG's box.
fn line_chart(x: &[f64], series: &[(&str, &[f64], &str)], x_title: &str, y_title: &str) -> String {
    let font = 12.0;
    let n = x.len();
    if n < 2 || series.is_empty() {
        return "<p>no data to plot</p>".into();
    }
    let (x0, x1) = (x[0], x[n - 1].max(x[0] + 1e-9));
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, s, _) in series {
        for &v in s.iter().take(n) {
            if v.is_finite() {
                y0 = y0.min(v);
                y1 = y1.max(v);
            }
        }
    }
    if !(y0.is_finite() && y1.is_finite()) {
        return "<p>no data to plot</p>".into();
    }
    y0 = y0.min(0.0);
    if y1 - y0 < 1e-9 {
        y1 = y0 + 1.0;
    }
    let pad = 0.04 * (y1 - y0);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let (yt, ystep) = ticks(y0, y1, 5);
    let ylabels: Vec<String> = yt.iter().map(|v| tick_label(*v, ystep)).collect();
    let ylab_w = ylabels
        .iter()
        .map(|l| text_width(l, font))
        .fold(0.0, f64::max);
    // Legend rows: swatch 14 px, 4 px gap, text, 18 px between items.
    let ml = 8.0 + 16.0 + 8.0 + ylab_w + 8.0;
    let mr = 24.0;
    let plot_w = WIDTH - ml - mr;
    let mut legend = Vec::new();
    let (mut lx, mut row) = (0.0, 0usize);
    for (label, _, color) in series {
        let w = 14.0 + 4.0 + text_width(label, font) + 18.0;
        if lx > 0.0 && lx + w > plot_w {
            lx = 0.0;
            row += 1;
        }
        legend.push((ml + lx, row, *label, *color));
        lx += w;
    }
    let mt = 10.0 + 18.0 * (row + 1) as f64 + 6.0;
    let plot_h = 240.0;
    let mb = 8.0 + font + 8.0 + font + 10.0;
    let h = mt + plot_h + mb;
    let px = |v: f64| ml + (v - x0) / (x1 - x0) * plot_w;
    let py = |v: f64| mt + (1.0 - (v - y0) / (y1 - y0)) * plot_h;
    let mut svg = format!(
        "<svg viewBox=\"0 0 {WIDTH} {h:.0}\" width=\"{WIDTH}\" height=\"{h:.0}\" xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\" font-size=\"{font}\">"
    );
    for (x, row, label, color) in &legend {
        let y = 10.0 + 18.0 * *row as f64;
        svg.push_str(&format!(
            "<rect x=\"{x:.0}\" y=\"{:.0}\" width=\"14\" height=\"3\" fill=\"{color}\"/><text x=\"{:.0}\" y=\"{:.0}\">{}</text>",
            y + 7.0,
            x + 18.0,
            y + 12.0,
            esc(label)
        ));
    }
    // Grid and y ticks.
    for (v, l) in yt.iter().zip(&ylabels) {
        let y = py(*v);
        svg.push_str(&format!(
            "<line x1=\"{ml:.0}\" x2=\"{:.0}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"{}\"/><text x=\"{:.0}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
            ml + plot_w,
            if *v == 0.0 { "#888" } else { "#e4e4e4" },
            ml - 6.0,
            y + 4.0,
            esc(l)
        ));
    }
    let (xt, xstep) = ticks(x0, x1, 8);
    for v in &xt {
        let x = px(*v);
        svg.push_str(&format!(
            "<line x1=\"{x:.1}\" x2=\"{x:.1}\" y1=\"{mt:.0}\" y2=\"{:.0}\" stroke=\"#e4e4e4\"/><text x=\"{x:.1}\" y=\"{:.0}\" text-anchor=\"middle\">{}</text>",
            mt + plot_h,
            mt + plot_h + 8.0 + font,
            tick_label(*v, xstep)
        ));
    }
    svg.push_str(&format!(
        "<rect x=\"{ml:.0}\" y=\"{mt:.0}\" width=\"{plot_w:.0}\" height=\"{plot_h:.0}\" fill=\"none\" stroke=\"#999\"/>"
    ));
    svg.push_str(&format!(
        "<text x=\"{:.0}\" y=\"{:.0}\" text-anchor=\"middle\">{}</text>",
        ml + plot_w / 2.0,
        h - 8.0,
        esc(x_title)
    ));
    svg.push_str(&format!(
        "<text transform=\"translate(20 {:.0}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
        mt + plot_h / 2.0,
        esc(y_title)
    ));
    for (_, s, color) in series {
        let pts = decimate(&x[..n], &s[..n.min(s.len())], px);
        let mut p = String::with_capacity(pts.len() * 10);
        for (c, y) in pts {
            p.push_str(&format!("{c},{:.1} ", py(y)));
        }
        svg.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"{color}\" stroke-width=\"1\" stroke-linejoin=\"round\" points=\"{}\"/>",
            p.trim_end()
        ));
    }
    svg.push_str("</svg>");
    svg
}

/// The error ladder as bars whose length is the rate RMSE (g/s), what each step cut, with the
/// trip fuel error as a label.
fn ladder(r: &Report) -> String {
    let font = 12.0;
    let (bar, gap) = (22.0, 8.0);
    let labels: Vec<String> = r
        .ladder
        .iter()
        .map(|l| {
            format!(
                "{:.4} g/s  (trip fuel error RMS {:.2} %, total {:+.2} %)",
                l.rmse_gps, l.rms_fuel_error_pct, l.total_fuel_error_pct
            )
        })
        .collect();
    let ml = 8.0
        + r.ladder
            .iter()
            .map(|l| text_width(&l.label, font))
            .fold(0.0, f64::max)
        + 12.0;
    let value_w = labels
        .iter()
        .map(|l| text_width(l, font))
        .fold(0.0, f64::max);
    let bar_max = (WIDTH - ml - value_w - 16.0).max(120.0);
    let width = ml + bar_max + value_w + 16.0;
    let top_rmse = r.ladder.iter().map(|l| l.rmse_gps).fold(1e-9, f64::max);
    let (_, step) = ticks(0.0, top_rmse, 5);
    // The axis ends on the first tick at or past the longest bar.
    let max = (top_rmse / step).ceil() * step;
    let (xt, step) = ticks(0.0, max * (1.0 + 1e-9), 5);
    let top = 8.0;
    let axis_y = top + (bar + gap) * r.ladder.len() as f64;
    let h = axis_y + 8.0 + font + 8.0 + font + 10.0;
    let mut svg = format!(
        "<svg viewBox=\"0 0 {width:.0} {h:.0}\" width=\"{width:.0}\" height=\"{h:.0}\" xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\" font-size=\"{font}\">"
    );
    let sx = |v: f64| ml + v / max * bar_max;
    for v in &xt {
        svg.push_str(&format!(
            "<line x1=\"{x:.1}\" x2=\"{x:.1}\" y1=\"{top:.0}\" y2=\"{axis_y:.0}\" stroke=\"#e4e4e4\"/><text x=\"{x:.1}\" y=\"{:.0}\" text-anchor=\"middle\">{}</text>",
            axis_y + 8.0 + font,
            tick_label(*v, step),
            x = sx(*v)
        ));
    }
    for (i, (l, value)) in r.ladder.iter().zip(&labels).enumerate() {
        let y = top + i as f64 * (bar + gap);
        let len = sx(l.rmse_gps) - ml;
        svg.push_str(&format!(
            "<text x=\"{:.0}\" y=\"{:.1}\" text-anchor=\"end\">{}</text><rect class=\"bar\" x=\"{ml:.0}\" y=\"{y:.1}\" width=\"{len:.1}\" height=\"{bar}\" fill=\"{}\"/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
            ml - 8.0,
            y + 15.0,
            esc(&l.label),
            COLORS[0],
            ml + len + 6.0,
            y + 15.0,
            esc(value)
        ));
    }
    svg.push_str(&format!(
        "<line x1=\"{ml:.0}\" x2=\"{ml:.0}\" y1=\"{top:.0}\" y2=\"{axis_y:.0}\" stroke=\"#666\"/><text x=\"{:.0}\" y=\"{:.0}\" text-anchor=\"middle\">rate RMSE, measured against predicted fuel rate (g/s)</text>",
        ml + bar_max / 2.0,
        h - 8.0
    ));
    svg.push_str("</svg>");
    svg
}

/// Indices of the trips to plot: all when there are at most [`MAX_PLOTTED`]; otherwise the
/// trip of the largest stretch first, then the others by their largest 30-s mean residual.
pub fn plotted(r: &Report) -> Vec<usize> {
    let trips = &r.plots.trips;
    let mut order: Vec<usize> = (0..trips.len()).collect();
    if trips.len() <= MAX_PLOTTED {
        return order;
    }
    order.sort_by(|&a, &b| {
        trips[b]
            .largest_gap_gps
            .total_cmp(&trips[a].largest_gap_gps)
    });
    if let Some(st) = r.stretches_before.first() {
        if let Some(k) = order.iter().position(|&i| trips[i].name == st.trip) {
            let i = order.remove(k);
            order.insert(0, i);
        }
    }
    order.truncate(MAX_PLOTTED);
    order
}

/// The table of every trip.
fn trip_table(r: &Report, shown: &[usize]) -> String {
    let mut s = String::from(
        "<table><tr><th>trip</th><th>duration (s)</th><th>fuel measured (g)</th><th>fuel error before (%)</th><th>fuel error after (%)</th><th>rate RMSE before (g/s)</th><th>rate RMSE after (g/s)</th><th>largest 30-s mean residual (g/s)</th><th>plotted</th></tr>",
    );
    for (i, t) in r.plots.trips.iter().enumerate() {
        let (eb, ea) = t.fuel_error_pct();
        let dur = match (t.time_s.first(), t.time_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        };
        s.push_str(&format!(
            "<tr><td>{}</td><td>{dur:.0}</td><td>{:.1}</td><td>{eb:+.2}</td><td>{ea:+.2}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td><td>{}</td></tr>",
            esc(&t.name),
            t.fuel_measured_g,
            t.rmse_before_gps,
            t.rmse_after_gps,
            t.largest_gap_gps,
            if shown.contains(&i) {
                format!("<a href=\"#trip{i}\">below</a>")
            } else {
                "no".into()
            }
        ));
    }
    s.push_str("</table>");
    s
}

/// The two plots of one trip.
fn trip_section(i: usize, t: &TripPlot, candidates: &[String]) -> String {
    let (eb, ea) = t.fuel_error_pct();
    let mut s = format!(
        "<h3 id=\"trip{i}\">{}</h3><p>Rate RMSE {:.4} g/s before, {:.4} g/s after; trip fuel error {eb:+.2} % before, {ea:+.2} % after.</p>",
        esc(&t.name),
        t.rmse_before_gps,
        t.rmse_after_gps
    );
    s.push_str("<h4>Measured and predicted fuel rate, before and after</h4>");
    // Measured underneath in grey; where nothing was added, before and after are one line.
    let same = t.before.len() == t.after.len()
        && t.before
            .iter()
            .zip(&t.after)
            .all(|(b, a)| (b - a).abs() < 1e-9);
    let fuel: Vec<(&str, &[f64], &str)> = if same {
        vec![
            ("measured", &t.measured, "#9a9a9a"),
            ("predicted (nothing was added)", &t.after, COLORS[0]),
        ]
    } else {
        vec![
            ("measured", &t.measured, "#9a9a9a"),
            ("predicted before", &t.before, COLORS[1]),
            ("predicted after", &t.after, COLORS[0]),
        ]
    };
    s.push_str(&line_chart(&t.time_s, &fuel, "time (s)", "fuel rate (g/s)"));
    let mut series: Vec<(&str, &[f64], &str)> = vec![("residual before", &t.residual0, "#999999")];
    for (k, (name, sig)) in candidates.iter().zip(&t.signatures).enumerate() {
        // A candidate that does nothing on this trip (grade on the flat) only clutters.
        if sig.iter().any(|v| v.abs() > 1e-4) {
            series.push((
                name.as_str(),
                sig.as_slice(),
                COLORS[(k + 2) % COLORS.len()],
            ));
        }
    }
    s.push_str("<h4>Residual (measured − predicted) against each candidate's fitted contribution, first round</h4>");
    s.push_str(&line_chart(
        &t.time_s,
        &series,
        "time (s)",
        "fuel rate (g/s)",
    ));
    s
}

/// The whole page.
pub fn page(r: &Report) -> String {
    let mut body = String::new();
    body.push_str("<h1>fueltwin diagnosis</h1>");
    body.push_str(&format!("<pre>{}</pre>", esc(&r.summary())));
    body.push_str("<h2>Error ladder</h2><p>Rate RMSE of the model as effects are added; the label gives the trip fuel error too.</p>");
    body.push_str(&ladder(r));
    let shown = plotted(r);
    body.push_str(&format!(
        "<h2>Trips</h2><p>{}</p>",
        if shown.len() < r.plots.trips.len() {
            format!(
                "{} trips; plotted below are the {} with the largest gaps.",
                r.plots.trips.len(),
                shown.len()
            )
        } else {
            format!("{} trip(s), all plotted below.", r.plots.trips.len())
        }
    ));
    body.push_str(&trip_table(r, &shown));
    for &i in &shown {
        body.push_str(&trip_section(i, &r.plots.trips[i], &r.plots.candidates));
    }
    body.push_str("<h2>Rounds</h2>");
    for (i, round) in r.rounds.iter().enumerate() {
        body.push_str(&format!("<h3>Round {} (rate RMSE {:.4} g/s){}</h3><table><tr><th>effect</th><th>parameter</th><th>RMSE after (g/s)</th><th>BIC drop</th><th>n_eff</th><th>CV gain</th><th>verdict</th></tr>", i + 1, round.rmse_gps, round.named.as_ref().map_or(String::new(), |n| format!(": named {}", esc(n)))));
        for c in &round.candidates {
            body.push_str(&format!(
                "<tr><td>{}</td><td>{}</td><td>{:.4}</td><td>{:.1}</td><td>{:.0}</td><td>{:.1} %</td><td>{}</td></tr>",
                esc(&c.effect),
                c.parameter.as_ref().map_or("switch".to_string(), |p| esc(&format!("{p} = {:.3} {}", c.value, c.unit))),
                c.rmse_after_gps,
                c.bic_drop,
                c.n_eff,
                100.0 * c.cv_gain,
                esc(&c.verdict)
            ));
        }
        body.push_str("</table>");
    }
    body.push_str("<h2>Stretches of persistent residual, before</h2><ul>");
    for s in &r.stretches_before {
        body.push_str(&format!(
            "<li>{} {:.0}–{:.0} s: {:+.3} g/s ({:+.1} g), {}</li>",
            esc(&s.trip),
            s.start_s,
            s.end_s,
            s.mean_residual_gps,
            s.missing_g,
            esc(&s.context)
        ));
    }
    body.push_str("</ul>");
    format!("<!doctype html><html><head><meta charset=\"utf-8\"><title>fueltwin diagnosis</title><style>body{{font-family:sans-serif;max-width:960px;margin:1em auto;padding:0 1em}} pre{{white-space:pre-wrap;overflow-wrap:anywhere}} table{{border-collapse:collapse;font-size:13px;width:100%}} td,th{{border:1px solid #bbb;padding:3px 6px;text-align:right}} td:first-child,th:first-child{{text-align:left;overflow-wrap:anywhere;min-width:14em}} td:last-child{{text-align:left}} h3{{overflow-wrap:anywhere}} svg{{display:block;max-width:100%;height:auto}}</style></head><body>{body}</body></html>\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_spikes_and_bounds_points() {
        let n = 360_000;
        let x: Vec<f64> = (0..n).map(|i| i as f64 * 0.1).collect();
        let mut y = vec![1.0; n];
        y[123_457] = 9.0;
        y[200_001] = -3.0;
        let pts = decimate(&x, &y, |v| v / 36_000.0 * 800.0);
        assert!(pts.len() <= 3 * 801, "{}", pts.len());
        assert!(pts.iter().any(|p| p.1 == 9.0));
        assert!(pts.iter().any(|p| p.1 == -3.0));
    }

    #[test]
    fn ticks_are_round() {
        let (t, step) = ticks(0.0, 0.255, 5);
        assert_eq!(step, 0.05);
        assert_eq!(t.len(), 6);
        assert_eq!(tick_label(t[1], step), "0.05");
        assert_eq!(tick_label(-0.0, 0.1), "0.0");
    }
}
