//! The HTML report: measured against predicted before and after, the residual against each
//! candidate's contribution, and the error ladder, as inline SVG (no scripts, no network).

use crate::diagnose::Report;

const COLORS: [&str; 8] = [
    "#1b6ca8", "#d1495b", "#2e933c", "#edae49", "#6a4c93", "#00798c", "#8d6a9f", "#555555",
];

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// A line chart of several series over a common x axis.
fn lines(title: &str, x: &[f64], series: &[(&str, &[f64])], x_unit: &str, y_unit: &str) -> String {
    let (w, h, ml, mb, mt) = (900.0, 260.0, 60.0, 30.0, 24.0);
    let n = series
        .iter()
        .map(|s| s.1.len())
        .min()
        .unwrap_or(0)
        .min(x.len());
    if n < 2 {
        return format!("<p>{}: no data</p>", esc(title));
    }
    let (x0, x1) = (x[0], x[n - 1].max(x[0] + 1e-9));
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, s) in series {
        for &v in &s[..n] {
            if v.is_finite() {
                y0 = y0.min(v);
                y1 = y1.max(v);
            }
        }
    }
    if y1.partial_cmp(&y0) != Some(std::cmp::Ordering::Greater) {
        y1 = y0 + 1.0;
    }
    let px = |v: f64| ml + (v - x0) / (x1 - x0) * (w - ml - 10.0);
    let py = |v: f64| mt + (1.0 - (v - y0) / (y1 - y0)) * (h - mt - mb);
    let mut svg = format!("<svg viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\" xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\" font-size=\"11\">");
    svg.push_str(&format!(
        "<text x=\"{ml}\" y=\"14\" font-size=\"13\">{}</text>",
        esc(title)
    ));
    svg.push_str(&format!(
        "<rect x=\"{ml}\" y=\"{mt}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#999\"/>",
        w - ml - 10.0,
        h - mt - mb
    ));
    for k in 0..=4 {
        let v = y0 + (y1 - y0) * k as f64 / 4.0;
        svg.push_str(&format!(
            "<text x=\"4\" y=\"{:.1}\">{v:.2}</text>",
            py(v) + 4.0
        ));
    }
    svg.push_str(&format!(
        "<text x=\"4\" y=\"{:.1}\">{}</text>",
        mt - 6.0,
        esc(y_unit)
    ));
    svg.push_str(&format!("<text x=\"{ml}\" y=\"{:.1}\">{x0:.0}</text><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{x1:.0} {}</text>", h - 10.0, w - 10.0, h - 10.0, esc(x_unit)));
    for (i, (label, s)) in series.iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        let pts: Vec<String> = (0..n)
            .filter(|&k| s[k].is_finite())
            .map(|k| format!("{:.1},{:.1}", px(x[k]), py(s[k])))
            .collect();
        svg.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"1\" points=\"{}\"/>",
            pts.join(" ")
        ));
        svg.push_str(&format!(
            "<text x=\"{:.1}\" y=\"{:.1}\" fill=\"{c}\">{}</text>",
            ml + 10.0 + 150.0 * i as f64,
            mt + 14.0,
            esc(label)
        ));
    }
    svg.push_str("</svg>");
    svg
}

/// The error ladder as bars: RMS trip fuel error (%) after each effect is added.
fn ladder(r: &Report) -> String {
    let (w, bar, gap, ml) = (900.0, 22.0, 8.0, 260.0);
    let h = 30.0 + (bar + gap) * r.ladder.len() as f64;
    let max = r
        .ladder
        .iter()
        .map(|l| l.rms_fuel_error_pct)
        .fold(0.1, f64::max);
    let mut svg = format!("<svg viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\" xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\" font-size=\"12\">");
    svg.push_str("<text x=\"4\" y=\"16\" font-size=\"13\">RMS trip fuel error as effects are added (%)</text>");
    for (i, l) in r.ladder.iter().enumerate() {
        let y = 26.0 + i as f64 * (bar + gap);
        let len = l.rms_fuel_error_pct / max * (w - ml - 80.0);
        svg.push_str(&format!(
            "<text x=\"4\" y=\"{:.1}\">{}</text>",
            y + 15.0,
            esc(&l.label)
        ));
        svg.push_str(&format!(
            "<rect x=\"{ml}\" y=\"{y:.1}\" width=\"{len:.1}\" height=\"{bar}\" fill=\"{}\"/>",
            COLORS[0]
        ));
        svg.push_str(&format!(
            "<text x=\"{:.1}\" y=\"{:.1}\">{:.2} % ({:.4} g/s)</text>",
            ml + len + 6.0,
            y + 15.0,
            l.rms_fuel_error_pct,
            l.rmse_gps
        ));
    }
    svg.push_str("</svg>");
    svg
}

/// The whole page.
pub fn page(r: &Report) -> String {
    let p = &r.plots;
    let mut body = String::new();
    body.push_str("<h1>fueltwin diagnosis</h1>");
    body.push_str(&format!("<pre>{}</pre>", esc(&r.summary())));
    body.push_str(&ladder(r));
    body.push_str(&lines(
        &format!(
            "{}: measured and predicted fuel rate, before and after",
            p.trip
        ),
        &p.time_s,
        &[
            ("measured", &p.measured),
            ("predicted before", &p.before),
            ("predicted after", &p.after),
        ],
        "s",
        "g/s",
    ));
    let mut series: Vec<(&str, &[f64])> = vec![("residual before", &p.residual0)];
    for (name, s) in &p.signatures {
        series.push((name.as_str(), s.as_slice()));
    }
    body.push_str(&lines(
        &format!(
            "{}: residual against each candidate's fitted contribution (first round)",
            p.trip
        ),
        &p.time_s,
        &series,
        "s",
        "g/s",
    ));
    body.push_str("<h2>Rounds</h2>");
    for (i, round) in r.rounds.iter().enumerate() {
        body.push_str(&format!("<h3>Round {} (rate RMSE {:.4} g/s){}</h3><table border=\"1\" cellpadding=\"3\"><tr><th>effect</th><th>parameter</th><th>RMSE after (g/s)</th><th>BIC drop</th><th>n_eff</th><th>CV gain</th><th>verdict</th></tr>", i + 1, round.rmse_gps, round.named.as_ref().map_or(String::new(), |n| format!(": named {n}"))));
        for c in &round.candidates {
            body.push_str(&format!(
                "<tr><td>{}</td><td>{}</td><td>{:.4}</td><td>{:.1}</td><td>{:.0}</td><td>{:.1} %</td><td>{}</td></tr>",
                esc(&c.effect),
                c.parameter.as_ref().map_or("switch".to_string(), |p| format!("{p} = {:.3} {}", c.value, c.unit)),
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
    format!("<!doctype html><html><head><meta charset=\"utf-8\"><title>fueltwin diagnosis</title></head><body style=\"font-family:sans-serif;max-width:960px\">{body}</body></html>\n")
}
