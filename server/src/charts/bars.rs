//! Horizontal diverging bar charts: signed weights around a zero line, positive to the right.
use std::fmt::Write;

use super::{esc, fmt_num, open_svg};

/// One bar.
pub struct Bar {
    pub label: String,
    /// Signed length (positive to the right).
    pub value: f64,
    /// What is written at the bar's end (the value itself when empty).
    pub value_label: String,
}

const W: f64 = 640.0;
const LABEL_W: f64 = 275.0;
const ROW: f64 = 30.0;
const TOP: f64 = 10.0;

/// The bars as an inline `<svg>` (positive weights in the accent colour, negative in a warm one);
/// `ends` names the two directions, e.g. `("dislikes", "likes")`, and `desc` says what the
/// lengths are.
pub fn bar_chart(title: &str, desc: &str, bars: &[Bar], ends: (&str, &str)) -> String {
    if bars.is_empty() {
        return format!(
            r#"<p class="muted chart-empty">No data yet for “{}”.</p>"#,
            esc(title)
        );
    }
    let max = bars
        .iter()
        .map(|b| b.value.abs())
        .fold(0.0, f64::max)
        .max(1e-9);
    let h = TOP * 2.0 + ROW * bars.len() as f64 + 14.0;
    // Room either side of the bars for the value labels, so they never run into the names.
    let plot_w = W - LABEL_W - 110.0;
    let zero = LABEL_W + 55.0 + plot_w / 2.0;
    let half = plot_w / 2.0;
    let mut out = String::new();
    open_svg(&mut out, W, h, title, desc, "bar-chart");
    let _ = write!(out, r#"<g data-points="{}">"#, bars.len());
    for (i, b) in bars.iter().enumerate() {
        let y = TOP + ROW * i as f64;
        let len = b.value.abs() / max * half;
        let (x, class) = if b.value >= 0.0 {
            (zero, "bar pos")
        } else {
            (zero - len, "bar neg")
        };
        let _ = write!(
            out,
            r#"<text x="{lx}" y="{ty:.1}" class="bar-label" text-anchor="end">{label}</text><rect x="{x:.1}" y="{ry:.1}" width="{len:.1}" height="{bh}" rx="3" class="{class}"><title>{label}: {v}</title></rect><text x="{vx:.1}" y="{ty:.1}" class="tick" text-anchor="{anchor}">{v}</text>"#,
            lx = LABEL_W - 10.0,
            ty = y + ROW / 2.0 + 4.0,
            label = esc(&b.label),
            ry = y + 5.0,
            bh = ROW - 10.0,
            v = if b.value_label.is_empty() {
                fmt_num(b.value)
            } else {
                esc(&b.value_label)
            },
            vx = if b.value >= 0.0 {
                zero + len + 5.0
            } else {
                zero - len - 5.0
            },
            anchor = if b.value >= 0.0 { "start" } else { "end" },
        );
    }
    let bottom = TOP + ROW * bars.len() as f64;
    let _ = write!(
        out,
        r#"<line x1="{zero:.1}" x2="{zero:.1}" y1="{TOP}" y2="{bottom:.1}" class="axis"/><text x="{:.1}" y="{:.1}" class="tick" text-anchor="start">{}</text><text x="{:.1}" y="{:.1}" class="tick" text-anchor="end">{}</text></g></svg>"#,
        zero - half,
        bottom + 16.0,
        esc(ends.0),
        zero + half,
        bottom + 16.0,
        esc(ends.1),
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_weight_gets_a_bar_on_its_side_of_zero() {
        let svg = bar_chart(
            "weights",
            "how much more often each is picked",
            &[
                Bar {
                    label: "standing".into(),
                    value: 0.8,
                    value_label: "2×".into(),
                },
                Bar {
                    label: "long".into(),
                    value: -0.4,
                    value_label: String::new(),
                },
            ],
            ("◀ dislikes", "likes ▶"),
        );
        assert_eq!(svg.matches("class=\"bar pos\"").count(), 1);
        assert_eq!(svg.matches("class=\"bar neg\"").count(), 1);
        assert!(
            svg.contains(">2×</text>") && svg.contains(">-0.4</text>"),
            "{svg}"
        );
    }
}
