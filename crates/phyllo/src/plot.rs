//! Small self-contained SVG plots for reports: series of means with ±SE bands over time with
//! night shading, grouped bar charts of histograms, a measured-against-true histogram, and
//! measured points with fitted curves.

use std::fmt::Write as _;

/// One series: a name and points (x, mean, standard error).
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// The legend's name.
    pub name: String,
    /// (x, mean, standard error) per point.
    pub points: Vec<(f64, f64, f64)>,
}

const COLOURS: [&str; 6] = [
    "#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02",
];

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// A plot of `series` against time (h), nights shaded, as an SVG document.
pub fn time_plot(title: &str, y_label: &str, series: &[Series], nights: &[(f64, f64)]) -> String {
    let (w, h) = (720.0, 360.0);
    let (l, r, t, b) = (70.0, 150.0, 40.0, 50.0);
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in pts {
        let se = if p.2.is_finite() { p.2 } else { 0.0 };
        x0 = x0.min(p.0);
        x1 = x1.max(p.0);
        y0 = y0.min(p.1 - se);
        y1 = y1.max(p.1 + se);
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 - x0 < 1e-9 {
        x1 = x0 + 1.0;
    }
    let pad = 0.05 * (y1 - y0).max(1e-9);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let sx = |x: f64| l + (x - x0) / (x1 - x0) * (w - l - r);
    let sy = |y: f64| h - b - (y - y0) / (y1 - y0) * (h - t - b);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n\
         <text x=\"{}\" y=\"22\" font-size=\"15\" text-anchor=\"middle\">{}</text>\n",
        (l + w - r) / 2.0,
        esc(title)
    );
    for &(a, c) in nights {
        let (a, c) = (a.max(x0), c.min(x1));
        if c > a {
            s += &format!(
                "<rect x=\"{:.1}\" y=\"{t}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#d8d8e8\"/>\n",
                sx(a),
                sx(c) - sx(a),
                h - t - b
            );
        }
    }
    // Axes and ticks.
    s += &format!(
        "<line x1=\"{l}\" y1=\"{0}\" x2=\"{1}\" y2=\"{0}\" stroke=\"black\"/>\n<line x1=\"{l}\" y1=\"{t}\" x2=\"{l}\" y2=\"{0}\" stroke=\"black\"/>\n",
        h - b,
        w - r
    );
    for i in 0..=5 {
        let xv = x0 + (x1 - x0) * f64::from(i) / 5.0;
        let yv = y0 + (y1 - y0) * f64::from(i) / 5.0;
        s += &format!(
            "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{xv:.1}</text>\n<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>\n",
            sx(xv),
            h - b + 18.0,
            l - 6.0,
            sy(yv) + 4.0,
            format_value(yv)
        );
    }
    s += &format!(
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">time (h)</text>\n<text x=\"16\" y=\"{}\" transform=\"rotate(-90 16 {})\" text-anchor=\"middle\">{}</text>\n",
        (l + w - r) / 2.0,
        h - 10.0,
        (t + h - b) / 2.0,
        (t + h - b) / 2.0,
        esc(y_label)
    );
    for (k, ser) in series.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let p: Vec<&(f64, f64, f64)> = ser.points.iter().filter(|p| p.1.is_finite()).collect();
        if p.len() > 1 {
            let upper: Vec<String> = p
                .iter()
                .map(|q| format!("{:.1},{:.1}", sx(q.0), sy(q.1 + q.2.max(0.0))))
                .collect();
            let lower: Vec<String> = p
                .iter()
                .rev()
                .map(|q| format!("{:.1},{:.1}", sx(q.0), sy(q.1 - q.2.max(0.0))))
                .collect();
            s += &format!(
                "<polygon points=\"{} {}\" fill=\"{c}\" fill-opacity=\"0.2\" stroke=\"none\"/>\n",
                upper.join(" "),
                lower.join(" ")
            );
        }
        let line: Vec<String> = p
            .iter()
            .map(|q| format!("{:.1},{:.1}", sx(q.0), sy(q.1)))
            .collect();
        s += &format!(
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"2\"/>\n",
            line.join(" ")
        );
        for q in &p {
            s += &format!(
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{c}\"/>\n",
                sx(q.0),
                sy(q.1)
            );
        }
        s += &legend_entry(w - r, t, k, c, &ser.name);
    }
    if !nights.is_empty() {
        s += &legend_entry(w - r, t, series.len(), "#d8d8e8", "night");
    }
    s += "</svg>\n";
    s
}

/// One group of [`curve_plot`]: measured points and a fitted curve.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveGroup {
    /// The legend's name.
    pub name: String,
    /// Measured (x, y).
    pub points: Vec<(f64, f64)>,
    /// The fitted curve, (x, y) in x order.
    pub curve: Vec<(f64, f64)>,
}

/// Measured points with their fitted curves, one colour per group, as an SVG document.
pub fn curve_plot(title: &str, x_label: &str, y_label: &str, groups: &[CurveGroup]) -> String {
    let (w, h) = (720.0, 400.0);
    let (l, r, t, b) = (70.0, 150.0, 40.0, 50.0);
    let all = groups
        .iter()
        .flat_map(|g| g.points.iter().chain(&g.curve))
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x1, mut y0, mut y1) = (f64::MIN, 0.0f64, f64::MIN);
    for p in all {
        x1 = x1.max(p.0);
        y0 = y0.min(p.1);
        y1 = y1.max(p.1);
    }
    if x1 <= 0.0 {
        x1 = 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    let y1 = y1 + 0.05 * (y1 - y0);
    let sx = |x: f64| l + x / x1 * (w - l - r);
    let sy = |y: f64| h - b - (y - y0) / (y1 - y0) * (h - t - b);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n\
         <text x=\"{}\" y=\"22\" font-size=\"15\" text-anchor=\"middle\">{}</text>\n\
         <line x1=\"{l}\" y1=\"{2}\" x2=\"{3}\" y2=\"{2}\" stroke=\"black\"/>\n\
         <line x1=\"{l}\" y1=\"{t}\" x2=\"{l}\" y2=\"{2}\" stroke=\"black\"/>\n",
        (l + w - r) / 2.0,
        esc(title),
        h - b,
        w - r
    );
    for i in 0..=5 {
        let xv = x1 * f64::from(i) / 5.0;
        let yv = y0 + (y1 - y0) * f64::from(i) / 5.0;
        s += &format!(
            "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>\n",
            sx(xv),
            h - b + 18.0,
            format_value(xv),
            l - 6.0,
            sy(yv) + 4.0,
            format_value(yv)
        );
    }
    s += &format!(
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n<text x=\"16\" y=\"{}\" transform=\"rotate(-90 16 {})\" text-anchor=\"middle\">{}</text>\n",
        (l + w - r) / 2.0,
        h - 10.0,
        esc(x_label),
        (t + h - b) / 2.0,
        (t + h - b) / 2.0,
        esc(y_label)
    );
    for (k, g) in groups.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        for p in g
            .points
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
        {
            s += &format!(
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"2.5\" fill=\"{c}\" fill-opacity=\"0.6\"/>\n",
                sx(p.0),
                sy(p.1)
            );
        }
        let line: Vec<String> = g
            .curve
            .iter()
            .filter(|p| p.1.is_finite())
            .map(|p| format!("{:.1},{:.1}", sx(p.0), sy(p.1)))
            .collect();
        s += &format!(
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"2\"/>\n",
            line.join(" ")
        );
        s += &legend_entry(w - r, t, k, c, &g.name);
    }
    s += "</svg>\n";
    s
}

/// Line `k` of the legend right of the plot area (which ends at `x_px`, starts at `top_px`).
fn legend_entry(x_px: f64, top_px: f64, k: usize, colour: &str, name: &str) -> String {
    let y = top_px + 20.0 * k as f64;
    format!(
        "<rect x=\"{}\" y=\"{y}\" width=\"12\" height=\"12\" fill=\"{colour}\"/><text x=\"{}\" y=\"{}\">{}</text>\n",
        x_px + 12.0,
        x_px + 30.0,
        y + 10.0,
        esc(name)
    )
}

fn format_value(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

/// A grouped bar chart: `shares[g][b]` for bins `[edges[b], edges[b + 1])`, one colour per
/// group, as an SVG document.
pub fn bar_plot(
    title: &str,
    x_label: &str,
    edges: &[f64],
    groups: &[(String, Vec<f64>)],
) -> String {
    let (w, h) = (720.0, 360.0);
    let (l, r, t, b) = (70.0, 150.0, 40.0, 50.0);
    let bins = edges.len().saturating_sub(1).max(1);
    let y1 = groups
        .iter()
        .flat_map(|g| g.1.iter().copied())
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max)
        .max(1e-9)
        * 1.1;
    let bw = (w - l - r) / bins as f64;
    let gw = bw * 0.8 / groups.len().max(1) as f64;
    let sy = |y: f64| h - b - y / y1 * (h - t - b);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n\
         <text x=\"{}\" y=\"22\" font-size=\"15\" text-anchor=\"middle\">{}</text>\n\
         <line x1=\"{l}\" y1=\"{2}\" x2=\"{3}\" y2=\"{2}\" stroke=\"black\"/>\n<line x1=\"{l}\" y1=\"{t}\" x2=\"{l}\" y2=\"{2}\" stroke=\"black\"/>\n",
        (l + w - r) / 2.0,
        esc(title),
        h - b,
        w - r
    );
    for (k, (name, shares)) in groups.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        for (i, v) in shares.iter().enumerate().take(bins) {
            if !v.is_finite() {
                continue;
            }
            let x = l + bw * i as f64 + bw * 0.1 + gw * k as f64;
            s += &format!(
                "<rect x=\"{x:.1}\" y=\"{:.1}\" width=\"{gw:.1}\" height=\"{:.1}\" fill=\"{c}\"/>\n",
                sy(*v),
                h - b - sy(*v)
            );
        }
        s += &legend_entry(w - r, t, k, c, name);
    }
    for (i, e) in edges.iter().enumerate() {
        s += &format!(
            "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{e:.0}</text>\n",
            l + bw * i as f64,
            h - b + 18.0
        );
    }
    for i in 0..=4 {
        let yv = y1 * f64::from(i) / 4.0;
        s += &format!(
            "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>\n",
            l - 6.0,
            sy(yv) + 4.0,
            format_value(yv)
        );
    }
    s += &format!(
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n<text x=\"16\" y=\"{}\" transform=\"rotate(-90 16 {})\" text-anchor=\"middle\">area-weighted share</text>\n</svg>\n",
        (l + w - r) / 2.0,
        h - 10.0,
        esc(x_label),
        (t + h - b) / 2.0,
        (t + h - b) / 2.0
    );
    s
}

/// An SVG bar chart of two histograms over 0°–90°: `measured` filled, `truth` outlined.
pub fn histogram_pair(measured: &[f64], truth: &[f64]) -> String {
    let (w, h, pad) = (360.0, 160.0, 24.0);
    let bins = measured.len().max(1) as f64;
    let top = measured.iter().chain(truth).copied().fold(0.01, f64::max);
    let bw = (w - 2.0 * pad) / bins;
    let mut s =
        format!("<svg xmlns='http://www.w3.org/2000/svg' width='{w}' height='{h}' font-size='10'>");
    for (k, (m, t)) in measured.iter().zip(truth).enumerate() {
        let x = pad + k as f64 * bw;
        let (hm, ht) = (m / top * (h - 2.0 * pad), t / top * (h - 2.0 * pad));
        let _ = write!(
            s,
            "<rect x='{:.1}' y='{:.1}' width='{:.1}' height='{hm:.1}' fill='#2a788e'/>\
             <rect x='{:.1}' y='{:.1}' width='{:.1}' height='{ht:.1}' fill='none' stroke='#fde725' stroke-width='2'/>",
            x + 1.0,
            h - pad - hm,
            bw - 2.0,
            x + 1.0,
            h - pad - ht,
            bw - 2.0
        );
        let _ = write!(
            s,
            "<text x='{:.1}' y='{:.1}'>{}</text>",
            x + 2.0,
            h - 8.0,
            k * 10
        );
    }
    s += "<text x='24' y='12'>zenith (°): filled = measured (A3D-weighted), outline = true</text></svg>";
    s
}

/// One panel of [`heat_map`]: a name and columns (x, the share of each class bottom-up).
#[derive(Clone, Debug, PartialEq)]
pub struct HeatPanel {
    /// The panel's name.
    pub name: String,
    /// (x, shares per class from the lowest class up), in x order.
    pub columns: Vec<(f64, Vec<f64>)>,
}

/// A heat map per panel, stacked: x (time) across, classes of width `class` up, the share in
/// shades of green (white 0, dark green the largest share of all panels), as an SVG document.
pub fn heat_map(
    title: &str,
    x_label: &str,
    y_label: &str,
    class: f64,
    panels: &[HeatPanel],
) -> String {
    let (w, ph) = (720.0, 200.0);
    let (l, r, t, gap) = (70.0, 90.0, 40.0, 40.0);
    let h = t + panels.len().max(1) as f64 * (ph + gap) + 10.0;
    let xs = panels.iter().flat_map(|p| p.columns.iter().map(|c| c.0));
    let (x0, x1) = xs.fold((f64::MAX, f64::MIN), |a, x| (a.0.min(x), a.1.max(x)));
    let (x0, x1) = if x0 <= x1 {
        (x0, if x1 > x0 { x1 } else { x0 + 1.0 })
    } else {
        (0.0, 1.0)
    };
    let classes = panels
        .iter()
        .flat_map(|p| p.columns.iter().map(|c| c.1.len()))
        .max()
        .unwrap_or(0)
        .max(1);
    let top = panels
        .iter()
        .flat_map(|p| p.columns.iter().flat_map(|c| c.1.iter().copied()))
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max)
        .max(1e-9);
    let sx = |x: f64| l + (x - x0) / (x1 - x0) * (w - l - r);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n\
         <text x=\"{}\" y=\"22\" font-size=\"15\" text-anchor=\"middle\">{}</text>\n",
        (l + w - r) / 2.0,
        esc(title)
    );
    for (k, p) in panels.iter().enumerate() {
        let y_top = t + k as f64 * (ph + gap);
        let y_bottom = y_top + ph;
        let cell_h = ph / classes as f64;
        for (i, (x, shares)) in p.columns.iter().enumerate() {
            // Each column reaches halfway to its neighbours.
            let left = if i == 0 {
                *x
            } else {
                0.5 * (p.columns[i - 1].0 + x)
            };
            let right = if i + 1 == p.columns.len() {
                *x
            } else {
                0.5 * (x + p.columns[i + 1].0)
            };
            let (a, b) = (sx(left), sx(right).max(sx(left) + 2.0));
            for (c, v) in shares.iter().enumerate() {
                let f = if v.is_finite() {
                    (v / top).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let g = |lo: f64, hi: f64| (hi + (lo - hi) * f).round() as u8;
                s += &format!(
                    "<rect x=\"{a:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{cell_h:.1}\" fill=\"rgb({},{},{})\"/>\n",
                    y_bottom - (c as f64 + 1.0) * cell_h,
                    b - a,
                    g(0.0, 255.0),
                    g(100.0, 255.0),
                    g(0.0, 255.0)
                );
            }
        }
        s += &format!(
            "<rect x=\"{l}\" y=\"{y_top}\" width=\"{}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/>\n\
             <text x=\"{}\" y=\"{}\">{}</text>\n",
            w - l - r,
            w - r + 8.0,
            y_top + 14.0,
            esc(&p.name)
        );
        for c in 0..=classes {
            if c % 3 == 0 {
                s += &format!(
                    "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{:.0}</text>\n",
                    l - 6.0,
                    y_bottom - c as f64 * cell_h + 4.0,
                    c as f64 * class
                );
            }
        }
        for i in 0..=5 {
            let xv = x0 + (x1 - x0) * f64::from(i) / 5.0;
            s += &format!(
                "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{xv:.1}</text>\n",
                sx(xv),
                y_bottom + 16.0
            );
        }
        s += &format!(
            "<text x=\"16\" y=\"{0}\" transform=\"rotate(-90 16 {0})\" text-anchor=\"middle\">{1}</text>\n",
            (y_top + y_bottom) / 2.0,
            esc(y_label)
        );
    }
    s += &format!(
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n</svg>\n",
        (l + w - r) / 2.0,
        h - 4.0,
        esc(x_label)
    );
    s
}
