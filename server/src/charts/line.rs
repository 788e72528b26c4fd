//! Line charts: one or more series over a numeric x axis (iterations, sessions seen) or over
//! named categories (weeks).
use std::fmt::Write;

use super::{Frame, PALETTE, count_ticks, esc, fmt_num, nice_ticks, open_svg, thin_every};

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
    /// Labels for x = 0, 1, 2 … instead of numbers (e.g. weeks).
    pub x_categories: Option<Vec<String>>,
    /// The y axis: from zero (counts, errors) or from the data's minimum.
    pub y_axis: YAxis,
    /// The drawing's size; pick the one the page draws it at, so text keeps its size.
    pub frame: Frame,
}

/// How the y axis is scaled (always from the data, with round ticks including its maximum).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum YAxis {
    /// Whole numbers from 0 (counts).
    Counts,
    /// From 0 (durations, errors).
    FromZero,
    /// From about the data's minimum (likelihoods that never reach 0).
    FromData,
}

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
    let f = c.frame;
    let (left, right, top, bottom) = f.plot();
    let y_lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
    let y_hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let y_ticks = match c.y_axis {
        YAxis::Counts => count_ticks(y_hi, 4),
        YAxis::FromZero => nice_ticks(y_lo.min(0.0), y_hi, 4),
        YAxis::FromData => nice_ticks(y_lo, y_hi, 4),
    };
    let (y0, y1) = (y_ticks[0], *y_ticks.last().unwrap_or(&y_hi));
    let x_lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
    let mut x_hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if x_hi <= x_lo {
        x_hi = x_lo + 1.0;
    }
    let px = |x: f64| left + (x - x_lo) / (x_hi - x_lo) * (right - left);
    let py = |y: f64| top + (1.0 - (y - y0) / (y1 - y0).max(1e-12)) * (bottom - top);

    let mut out = String::new();
    let n_points: usize = c.series.iter().map(|s| s.points.len()).sum();
    let class = if f.width < Frame::WIDE.width {
        "line-chart compact"
    } else {
        "line-chart"
    };
    open_svg(
        &mut out,
        f.width,
        f.height,
        c.title,
        &format!("{} against {}", c.y_label, c.x_label),
        class,
    );
    let _ = write!(
        out,
        r#"<g class="grid" data-points="{n_points}" data-plot="{left} {top} {right} {bottom}">"#
    );
    for t in &y_ticks {
        let y = py(*t);
        let _ = write!(
            out,
            r#"<line x1="{left}" x2="{right}" y1="{y:.1}" y2="{y:.1}" class="gridline"/><text x="{tx}" y="{ty:.1}" class="tick y-tick" text-anchor="end">{label}</text>"#,
            tx = left - 6.0,
            ty = y + 4.0,
            label = fmt_num(*t),
        );
    }
    // X ticks: the categories thinned so that neighbours never touch, or nice numeric ticks.
    let x_ticks: Vec<(f64, String)> = match &c.x_categories {
        Some(cats) => {
            let widest = cats.iter().map(|l| l.chars().count()).max().unwrap_or(0);
            let every = thin_every(cats.len(), f.label_width(widest), right - left);
            cats.iter()
                .enumerate()
                .filter(|(i, _)| i % every == 0)
                .map(|(i, l)| (i as f64, l.clone()))
                .collect()
        }
        None => nice_ticks(x_lo, x_hi, 5)
            .into_iter()
            .filter(|t| *t >= x_lo - 1e-9 && *t <= x_hi + 1e-9)
            .map(|t| (t, fmt_num(t)))
            .collect(),
    };
    for (x, label) in &x_ticks {
        let _ = write!(
            out,
            r#"<text x="{:.1}" y="{}" class="tick x-tick" text-anchor="middle">{}</text>"#,
            px(*x),
            bottom + f.tick_font + 8.0,
            esc(label)
        );
    }
    let _ = write!(
        out,
        r#"<line x1="{left}" x2="{left}" y1="{top}" y2="{bottom}" class="axis"/><line x1="{left}" x2="{right}" y1="{bottom}" y2="{bottom}" class="axis"/>"#,
    );
    let _ = write!(
        out,
        r#"<text x="{:.1}" y="{}" class="axis-label" text-anchor="middle">{}</text><text x="12" y="{:.1}" class="axis-label" text-anchor="middle" transform="rotate(-90 12 {:.1})">{}</text></g>"#,
        left + (right - left) / 2.0,
        f.height - 8.0,
        esc(c.x_label),
        top + (bottom - top) / 2.0,
        top + (bottom - top) / 2.0,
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
        let mut x = left;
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
            title: "Errors",
            x_label: "iteration",
            y_label: "minutes",
            series: vec![Series {
                label: "Pelvic tilt".into(),
                points,
            }],
            x_categories: None,
            y_axis: YAxis::FromData,
            frame: Frame::WIDE,
        })
    }

    fn weekly(counts: &[f64], frame: Frame) -> String {
        line_chart(&LineChart {
            title: "back activities per week",
            x_label: "week starting",
            y_label: "activities",
            series: vec![Series {
                label: String::new(),
                points: counts
                    .iter()
                    .enumerate()
                    .map(|(i, c)| (i as f64, Some(*c)))
                    .collect(),
            }],
            x_categories: Some(
                (0..counts.len())
                    .map(|i| format!("{} Nov", i + 1))
                    .collect(),
            ),
            y_axis: YAxis::Counts,
            frame,
        })
    }

    /// The numbers of attribute `name` of every element starting with `tag`.
    fn attrs(svg: &str, tag: &str, name: &str) -> Vec<f64> {
        svg.split(tag)
            .skip(1)
            .filter_map(|el| {
                let el = &el[..el.find('>')?];
                let at = el.find(&format!(" {name}=\""))? + name.len() + 3;
                el[at..].split('"').next()?.parse().ok()
            })
            .collect()
    }

    fn plot_area(svg: &str) -> [f64; 4] {
        let at = svg.find("data-plot=\"").unwrap() + 11;
        let v: Vec<f64> = svg[at..]
            .split('"')
            .next()
            .unwrap()
            .split(' ')
            .map(|x| x.parse().unwrap())
            .collect();
        [v[0], v[1], v[2], v[3]]
    }

    /// The y tick labels, bottom first.
    fn y_ticks(svg: &str) -> Vec<f64> {
        svg.split("class=\"tick y-tick\" text-anchor=\"end\">")
            .skip(1)
            .map(|t| t.split('<').next().unwrap().parse().unwrap())
            .collect()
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

    #[test]
    fn every_point_is_inside_the_plotted_area_and_the_axis_holds_the_maximum() {
        // The counts that were drawn outside their axes (12 on 0–10, 46 on 0–40), and others.
        for counts in [
            vec![3.0, 12.0, 7.0],
            vec![46.0, 20.0, 31.0, 0.0],
            vec![1.0, 0.0],
            vec![0.0, 0.0, 2.0, 9.0, 101.0],
        ] {
            for frame in [Frame::COMPACT, Frame::WIDE] {
                let svg = weekly(&counts, frame);
                let [x0, y0, x1, y1] = plot_area(&svg);
                let (cx, cy) = (attrs(&svg, "<circle", "cx"), attrs(&svg, "<circle", "cy"));
                assert_eq!(cx.len(), counts.len());
                for (x, y) in cx.iter().zip(&cy) {
                    assert!(
                        (x0..=x1).contains(x) && (y0..=y1).contains(y),
                        "{counts:?}: point ({x}, {y}) outside {x0}…{x1} × {y0}…{y1}"
                    );
                }
                let ticks = y_ticks(&svg);
                let max = counts.iter().copied().fold(0.0, f64::max);
                assert_eq!(ticks[0], 0.0, "{counts:?}: the axis starts at 0: {ticks:?}");
                assert!(*ticks.last().unwrap() >= max, "{counts:?}: {ticks:?}");
                assert!(
                    ticks.iter().all(|t| t.fract() == 0.0),
                    "counts have whole ticks: {ticks:?}"
                );
            }
        }
    }

    #[test]
    fn week_labels_do_not_overlap() {
        for weeks in [2, 5, 9, 14, 30] {
            let counts = vec![1.0; weeks];
            let svg = weekly(&counts, Frame::COMPACT);
            let xs = attrs(&svg, "<text", "x");
            let labels: Vec<f64> = svg
                .split("<text")
                .skip(1)
                .zip(&xs)
                .filter(|(el, _)| el.contains("x-tick"))
                .map(|(_, x)| *x)
                .collect();
            assert!(!labels.is_empty());
            let width = Frame::COMPACT.label_width("30 Nov".len());
            for w in labels.windows(2) {
                assert!(w[1] - w[0] >= width, "{weeks} weeks: labels {labels:?}");
            }
        }
    }
}
