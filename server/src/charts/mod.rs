//! Charts drawn on the server as inline SVG, so that pages need no JavaScript or CDN and print
//! crisply: line charts (trends, convergence), diverging bar charts (preference weights) and the
//! execution-graph diagram. Hand-built rather than plotters because every chart here is a few
//! polylines and rectangles, and hand-built markup lets the page's CSS style and label them.
pub mod bars;
pub mod graph;
pub mod line;

use std::fmt::Write;

/// Series colours: distinguishable for common colour blindness and dark enough on white.
pub const PALETTE: [&str; 6] = [
    "#1d6f8f", "#c0612b", "#4a7f2f", "#7a4e9c", "#b3475d", "#2f7a74",
];

/// Escapes text for SVG/HTML content and attributes.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A short number for axis labels: no trailing zeros, at most three significant decimals.
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    let s = if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else if a >= 0.001 {
        format!("{v:.3}")
    } else {
        format!("{v:.1e}")
    };
    if s.contains('.') && !s.contains('e') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Evenly spaced "nice" tick values (steps of 1, 2 or 5 × 10ⁿ) covering `lo..=hi`: the first
/// tick is at or below `lo` and the last at or above `hi`, so an axis drawn from the first tick
/// to the last holds every value. An empty range at zero becomes 0…1 (a count of nothing is not
/// negative).
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    ticks_with_step(lo, hi, target, 0.0)
}

/// [`nice_ticks`] with whole-number steps, for counts (no "2.5 activities").
pub fn count_ticks(hi: f64, target: usize) -> Vec<f64> {
    ticks_with_step(0.0, hi.max(0.0), target, 1.0)
}

fn ticks_with_step(lo: f64, hi: f64, target: usize, min_step: f64) -> Vec<f64> {
    let (lo, hi) = if !(lo.is_finite() && hi.is_finite()) {
        (0.0, 1.0)
    } else if (hi - lo).abs() < 1e-12 {
        if lo.abs() < 1e-12 {
            (0.0, 1.0)
        } else {
            (lo - lo.abs() * 0.5, hi + hi.abs() * 0.5)
        }
    } else {
        (lo.min(hi), hi.max(lo))
    };
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * mag)
        .max(min_step);
    let first = (lo / step + 1e-9).floor();
    let last = (hi / step - 1e-9).ceil();
    // `step` ≥ the range / target, so there are at most target + 2 steps.
    let n = ((last - first).round() as usize).max(1);
    (0..=n)
        .map(|i| {
            let t = (first + i as f64) * step;
            if t.abs() < step * 1e-9 { 0.0 } else { t }
        })
        .collect()
}

/// The drawing area of a chart in SVG units. The tick font size mirrors `style.css`, so
/// that labels can be spaced without overlapping; each size is chosen so that the chart is
/// drawn at about its own size in the page (a chart scaled down shrinks its text).
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub width: f64,
    pub height: f64,
    pub left: f64,
    pub right: f64,
    pub top: f64,
    pub bottom: f64,
    /// Font size of tick labels (`.chart .tick`, `.chart.compact .tick`).
    pub tick_font: f64,
}

impl Frame {
    /// Full-width charts (model quality), about 480 px wide in the page.
    pub const WIDE: Frame = Frame {
        width: 480.0,
        height: 260.0,
        left: 58.0,
        right: 14.0,
        top: 28.0,
        bottom: 48.0,
        tick_font: 11.0,
    };
    /// Small multiples (one per body-part group), about 300 px wide in the page.
    pub const COMPACT: Frame = Frame {
        width: 300.0,
        height: 190.0,
        left: 48.0,
        // Room for half of the last week's label, centred on the last point.
        right: 24.0,
        top: 12.0,
        bottom: 42.0,
        tick_font: 12.0,
    };

    /// The plotted area: `(x0, x1, y0, y1)` with y0 the top.
    pub fn plot(&self) -> (f64, f64, f64, f64) {
        (
            self.left,
            self.width - self.right,
            self.top,
            self.height - self.bottom,
        )
    }

    /// About how wide a tick label of `chars` characters is drawn (digits and lower case
    /// letters average a little over half the font size).
    pub fn label_width(&self, chars: usize) -> f64 {
        chars as f64 * self.tick_font * 0.62
    }
}

/// Which of `n` evenly spaced labels to draw, each `width` units wide over `span` units, so
/// that neighbours keep a gap: every k-th one, from the first.
pub fn thin_every(n: usize, width: f64, span: f64) -> usize {
    if n < 2 {
        return 1;
    }
    let spacing = span / (n - 1) as f64;
    let needed = width + 8.0;
    ((needed / spacing).ceil() as usize).max(1)
}

/// The opening `<svg>` tag with an accessible name and description.
fn open_svg(out: &mut String, width: f64, height: f64, title: &str, desc: &str, class: &str) {
    let _ = write!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" class="chart {class}" viewBox="0 0 {width} {height}" role="img" aria-label="{t}"><title>{t}</title><desc>{d}</desc>"#,
        t = esc(title),
        d = esc(desc),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_ticks_cover_the_range_in_round_steps() {
        let t = nice_ticks(0.0, 0.93, 4);
        assert_eq!(t.first(), Some(&0.0));
        assert!(*t.last().unwrap() >= 0.93);
        assert!((t[1] - t[0] - 0.2).abs() < 1e-9 || (t[1] - t[0] - 0.5).abs() < 1e-9);
    }

    #[test]
    fn the_last_tick_is_at_or_above_the_maximum() {
        // 12 on a 0–10 axis and 46 on 0–40 were drawn outside their charts.
        for (hi, target) in [
            (12.0, 4),
            (46.0, 4),
            (7.0, 4),
            (101.0, 5),
            (0.93, 4),
            (3.0, 3),
        ] {
            let t = count_ticks(hi, target);
            assert_eq!(t[0], 0.0, "{hi}: {t:?}");
            assert!(*t.last().unwrap() >= hi, "{hi}: {t:?}");
            assert!(t.len() <= target + 3, "{hi}: {t:?}");
            let n = nice_ticks(0.0, hi, target);
            assert!(n[0] == 0.0 && *n.last().unwrap() >= hi, "{hi}: {n:?}");
        }
        assert_eq!(count_ticks(12.0, 4), vec![0.0, 5.0, 10.0, 15.0]);
    }

    #[test]
    fn counts_step_in_whole_numbers_and_nothing_is_zero_to_one() {
        assert_eq!(count_ticks(2.0, 4), vec![0.0, 1.0, 2.0]);
        assert_eq!(count_ticks(0.0, 4), vec![0.0, 1.0]);
        assert_eq!(nice_ticks(0.0, 0.0, 4), vec![0.0, 0.5, 1.0]);
    }

    #[test]
    fn labels_are_thinned_to_keep_a_gap() {
        // 12 labels 30 units wide over 200 units: 18 units apart, so every third.
        let every = thin_every(12, 30.0, 200.0);
        assert!(200.0 / 11.0 * every as f64 >= 30.0, "{every}");
        assert_eq!(thin_every(3, 30.0, 200.0), 1);
    }

    #[test]
    fn numbers_lose_trailing_zeros() {
        assert_eq!(fmt_num(2.50), "2.5");
        assert_eq!(fmt_num(120.0), "120");
        assert_eq!(fmt_num(0.0), "0");
    }

    #[test]
    fn text_is_escaped() {
        assert_eq!(esc("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
