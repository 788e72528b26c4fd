//! Line charts: one or more series over a numeric x axis (iterations, sessions seen) or over
//! named categories (weeks).
use std::fmt::Write;

use super::{PALETTE, esc, fmt_num, nice_ticks, open_svg};

/// One named series of `(x, y)` points; `None` y values leave a gap.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, Option<f64>)>,
}

/// What to draw.
pub struct LineChart<'a> {
    /// Accessible name (also the tooltip).
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: Vec<Series>,
    /// Labels for x = 0, 1, 2 … instead of numbers (e.g. ISO weeks).
    pub x_categories: Option<Vec<String>>,
    /// Start the y axis at zero (counts, errors) rather than at the data's minimum.
    pub y_from_zero: bool,
}

const W: f64 = 640.0;
const H: f64 = 280.0;
const LEFT: f64 = 62.0;
const RIGHT: f64 = 16.0;
const TOP: f64 = 28.0;
const BOTTOM: f64 = 48.0;

/// The chart as an inline `<svg>`; a short note instead when there is nothing to draw.
pub fn line_chart(c: &LineChart) -> String {
    let ys: Vec<f64> = c
        .series
        .iter()
        .flat_map(|s| s.points.iter().filter_map(|p| p.1))
        .filter(|y| y.is_finite())
        .collect();
    let xs: Vec<f64> = c
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .collect();
    if ys.is_empty() {
        return format!(
            r#"<p class="muted chart-empty">No data yet for “{}”.</p>"#,
            esc(c.title)
        );
    }
    let mut y_lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
    let y_hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if c.y_from_zero {
        y_lo = y_lo.min(0.0);
    }
    let y_ticks = nice_ticks(y_lo, y_hi, 4);
    let (y0, y1) = (y_ticks[0], *y_ticks.last().unwrap_or(&y_hi));
    let x_lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
    let mut x_hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if x_hi <= x_lo {
        x_hi = x_lo + 1.0;
    }
    let px = |x: f64| LEFT + (x - x_lo) / (x_hi - x_lo) * (W - LEFT - RIGHT);
    let py = |y: f64| TOP + (1.0 - (y - y0) / (y1 - y0).max(1e-12)) * (H - TOP - BOTTOM);

    let mut out = String::new();
    let n_points: usize = c.series.iter().map(|s| s.points.len()).sum();
    open_svg(
        &mut out,
        W,
        H,
        c.title,
        &format!("{} against {}", c.y_label, c.x_label),
        "line-chart",
    );
    let _ = write!(out, r#"<g class="grid" data-points="{n_points}">"#);
    for t in &y_ticks {
        let y = py(*t);
        let _ = write!(
            out,
            r#"<line x1="{LEFT}" x2="{x2}" y1="{y:.1}" y2="{y:.1}" class="gridline"/><text x="{tx}" y="{ty:.1}" class="tick" text-anchor="end">{label}</text>"#,
            x2 = W - RIGHT,
            tx = LEFT - 6.0,
            ty = y + 4.0,
            label = fmt_num(*t),
        );
    }
    // X ticks: every category (thinned to at most ~10), or nice numeric ticks.
    let x_ticks: Vec<(f64, String)> = match &c.x_categories {
        Some(cats) => {
            let every = cats.len().div_ceil(10).max(1);
            cats.iter()
                .enumerate()
                .filter(|(i, _)| i % every == 0)
                .map(|(i, l)| (i as f64, l.clone()))
                .collect()
        }
        None => nice_ticks(x_lo, x_hi, 6)
            .into_iter()
            .filter(|t| *t >= x_lo - 1e-9 && *t <= x_hi + 1e-9)
            .map(|t| (t, fmt_num(t)))
            .collect(),
    };
    for (x, label) in &x_ticks {
        let _ = write!(
            out,
            r#"<text x="{:.1}" y="{}" class="tick" text-anchor="middle">{}</text>"#,
            px(*x),
            H - BOTTOM + 16.0,
            esc(label)
        );
    }
    let _ = write!(
        out,
        r#"<line x1="{LEFT}" x2="{LEFT}" y1="{TOP}" y2="{b}" class="axis"/><line x1="{LEFT}" x2="{r}" y1="{b}" y2="{b}" class="axis"/>"#,
        b = H - BOTTOM,
        r = W - RIGHT
    );
    let _ = write!(
        out,
        r#"<text x="{:.1}" y="{}" class="axis-label" text-anchor="middle">{}</text><text x="14" y="{:.1}" class="axis-label" text-anchor="middle" transform="rotate(-90 14 {:.1})">{}</text></g>"#,
        LEFT + (W - LEFT - RIGHT) / 2.0,
        H - 10.0,
        esc(c.x_label),
        TOP + (H - TOP - BOTTOM) / 2.0,
        TOP + (H - TOP - BOTTOM) / 2.0,
        esc(c.y_label),
    );
    for (i, s) in c.series.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let _ = write!(
            out,
            r#"<g class="series" data-series="{}" stroke="{colour}" fill="{colour}">"#,
            esc(&s.label)
        );
        // Split at gaps so that a missing week does not draw a misleading straight line.
        let mut run: Vec<String> = vec![];
        let flush = |run: &mut Vec<String>, out: &mut String| {
            if run.len() > 1 {
                let _ = write!(
                    out,
                    r#"<polyline fill="none" stroke-width="2.2" stroke-linejoin="round" points="{}"/>"#,
                    run.join(" ")
                );
            }
            run.clear();
        };
        for (x, y) in &s.points {
            match y.filter(|y| y.is_finite()) {
                Some(y) => run.push(format!("{:.1},{:.1}", px(*x), py(y))),
                None => flush(&mut run, &mut out),
            }
        }
        flush(&mut run, &mut out);
        if s.points.len() <= 60 {
            for (x, y) in &s.points {
                if let Some(y) = y.filter(|y| y.is_finite()) {
                    let xl = match &c.x_categories {
                        Some(cats) => cats.get(*x as usize).cloned().unwrap_or_default(),
                        None => fmt_num(*x),
                    };
                    let _ = write!(
                        out,
                        r#"<circle cx="{:.1}" cy="{:.1}" r="3" stroke="none" class="point"><title>{}: {} = {}</title></circle>"#,
                        px(*x),
                        py(y),
                        esc(&s.label),
                        esc(&xl),
                        fmt_num(y)
                    );
                }
            }
        }
        out.push_str("</g>");
    }
    if c.series.len() > 1 || c.series.first().is_some_and(|s| !s.label.is_empty()) {
        let mut x = LEFT;
        out.push_str(r#"<g class="legend">"#);
        for (i, s) in c.series.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let _ = write!(
                out,
                r#"<rect x="{x:.1}" y="8" width="12" height="12" rx="2" fill="{colour}"/><text x="{:.1}" y="18" class="legend-text">{}</text>"#,
                x + 16.0,
                esc(&s.label)
            );
            x += 16.0 + 7.0 * s.label.chars().count() as f64 + 18.0;
        }
        out.push_str("</g>");
    }
    out.push_str("</svg>");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chart(points: Vec<(f64, Option<f64>)>) -> String {
        line_chart(&LineChart {
            title: "NLL",
            x_label: "iteration",
            y_label: "NLL",
            series: vec![Series {
                label: "pelvic_tilt".into(),
                points,
            }],
            x_categories: None,
            y_from_zero: false,
        })
    }

    #[test]
    fn a_series_becomes_a_polyline_with_one_marker_per_point() {
        let svg = chart(vec![(1.0, Some(2.0)), (2.0, Some(1.5)), (3.0, Some(1.2))]);
        assert!(svg.starts_with("<svg"));
        assert_eq!(svg.matches("<polyline").count(), 1);
        assert_eq!(svg.matches("<circle").count(), 3);
    }

    #[test]
    fn a_gap_splits_the_line() {
        let svg = chart(vec![
            (0.0, Some(1.0)),
            (1.0, Some(2.0)),
            (2.0, None),
            (3.0, Some(1.0)),
            (4.0, Some(3.0)),
        ]);
        assert_eq!(svg.matches("<polyline").count(), 2);
    }

    #[test]
    fn no_data_gives_a_note_not_an_empty_chart() {
        assert!(chart(vec![]).contains("No data yet"));
    }
}
