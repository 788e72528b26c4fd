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

/// Evenly spaced "nice" tick values (steps of 1, 2 or 5 × 10ⁿ) covering `lo..=hi`.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let (lo, hi) = if (hi - lo).abs() < 1e-12 {
        (lo - 1.0, hi + 1.0)
    } else {
        (lo, hi)
    };
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).floor() * step;
    let mut ticks = vec![];
    let mut t = first;
    while t <= hi + step * 0.5 && ticks.len() < 20 {
        ticks.push(if t.abs() < step * 1e-9 { 0.0 } else { t });
        t += step;
    }
    ticks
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
