//! The care report and the pages a caregiver reads, in the browser at 1280 and 800 px: no
//! model jargon, stored names or raw timestamps reach a caregiver; the capability charts keep
//! their points inside their axes, their text legible and their labels apart; therapists still
//! see the model-quality section, with errors in minutes.
use std::collections::{BTreeSet, VecDeque};

use serde_json::Value;

use super::webdriver::Browser;
use super::{Server, login, logout, open, shot};

/// What a caregiver must not read: model symbols and names, stored keys, raw timestamps.
const JARGON: &[(&str, &str)] = &[
    ("theta", "θ"),
    ("NLL", r"\bNLL\b"),
    ("MSE", r"\bMSE\b"),
    ("squared seconds", "s²"),
    ("squared error", "(?i)squared error"),
    ("thesis", "(?i)thesis"),
    ("snake_case identifier", r"\b[a-z]+_[a-z_]+\b"),
    ("dotted id", r"\b[a-z]{2,}\.[a-z_]{2,}\b"),
    ("nanosecond timestamp", r"\d{2}:\d{2}:\d{2}\.\d{3,}"),
    ("ISO timestamp", r"\d{4}-\d{2}-\d{2}T\d{2}:\d{2}"),
    ("estimator", "(?i)estimator"),
    ("shadow check", "(?i)shadow check|kept previous"),
    ("inference", "(?i)inference"),
    ("k value", r"\bk = "),
];

/// Every text a reader can meet on the page: the visible text with `<details>` opened, tooltips,
/// accessible names and the charts' own titles and labels.
const PAGE_TEXT: &str = r#"
    document.querySelectorAll('details').forEach(d => d.open = true);
    const parts = [document.title, document.body.innerText];
    document.querySelectorAll('[title], [aria-label]').forEach(e => {
        for (const a of ['title', 'aria-label']) { const v = e.getAttribute(a); if (v) parts.push(v); }
    });
    document.querySelectorAll('svg title, svg desc, svg text').forEach(e => parts.push(e.textContent));
    return parts.join('\n');
"#;

/// The jargon found in the current page: `[name, match, context]` triples.
async fn jargon(b: &Browser) -> Vec<(String, String, String)> {
    let patterns = serde_json::to_string(JARGON).unwrap();
    let found = b
        .script(&format!(
            "const text = (() => {{ {PAGE_TEXT} }})(); const out = []; \
             for (const [name, p] of {patterns}) {{ \
               const flags = p.startsWith('(?i)') ? 'gi' : 'g'; \
               const re = new RegExp(p.replace('(?i)', ''), flags); let m; \
               while ((m = re.exec(text)) !== null) {{ \
                 out.push([name, m[0], text.slice(Math.max(0, m.index - 40), m.index + m[0].length + 40)]); \
                 if (out.length > 40) break; }} }} \
             return out;"
        ))
        .await;
    found
        .as_array()
        .cloned()
        .unwrap_or_default()
        .iter()
        .map(|t| {
            let s = |i: usize| t[i].as_str().unwrap_or_default().to_string();
            (s(0), s(1), s(2))
        })
        .collect()
}

/// Same-site pages linked from the current page (no sign-out, files, API or exports).
async fn links(b: &Browser) -> Vec<String> {
    let v = b
        .script(
            "return Array.from(document.querySelectorAll('a[href]')).map(a => a.getAttribute('href'));",
        )
        .await;
    v.as_array()
        .cloned()
        .unwrap_or_default()
        .iter()
        .filter_map(|h| h.as_str())
        .map(|h| h.split('#').next().unwrap_or_default().to_string())
        .filter(|h| {
            h.starts_with('/')
                && !h.starts_with("/static")
                && !h.starts_with("/api")
                && !h.starts_with("/logout")
                && !h.contains("csv")
                && !h.contains("export")
        })
        .collect()
}

/// Opens every page the signed-in user can reach by links from the patient list and returns
/// the jargon found, by page, and the pages read.
async fn crawl(b: &Browser, server: &Server) -> (Vec<String>, Vec<String>) {
    let mut queue = VecDeque::from(["/patients".to_string()]);
    let mut seen = BTreeSet::new();
    let (mut problems, mut read) = (vec![], vec![]);
    while let Some(path) = queue.pop_front() {
        if !seen.insert(path.clone()) || seen.len() > 40 {
            continue;
        }
        open(b, server, &path).await;
        for (name, m, context) in jargon(b).await {
            problems.push(format!("{path}: {name} “{m}” in “…{context}…”"));
        }
        read.push(path.clone());
        for l in links(b).await {
            if !seen.contains(&l) {
                queue.push_back(l);
            }
        }
    }
    (problems, read)
}

/// Per chart of the report: the smallest rendered tick and label size in CSS px, pairs of
/// labels that overlap, and points outside the plotted area.
const CHART_CHECK: &str = r#"
    const out = [];
    document.querySelectorAll('.report-section svg.chart').forEach(svg => {
        const vb = svg.viewBox.baseVal;
        const scale = svg.getBoundingClientRect().width / vb.width;
        const texts = Array.from(svg.querySelectorAll('text'));
        const sizes = texts.map(t => parseFloat(getComputedStyle(t).fontSize) * scale);
        const rects = texts.map(t => t.getBoundingClientRect());
        const frame = svg.getBoundingClientRect();
        const clipped = texts.filter((t, i) => t.textContent.trim() !== '' && (rects[i].left < frame.left - 1
            || rects[i].right > frame.right + 1 || rects[i].top < frame.top - 1 || rects[i].bottom > frame.bottom + 1))
            .map(t => t.textContent);
        const overlaps = [];
        for (let i = 0; i < rects.length; i++) for (let j = i + 1; j < rects.length; j++) {
            const a = rects[i], c = rects[j];
            const w = Math.min(a.right, c.right) - Math.max(a.left, c.left);
            const h = Math.min(a.bottom, c.bottom) - Math.max(a.top, c.top);
            if (w > 1 && h > 1) overlaps.push(texts[i].textContent + ' / ' + texts[j].textContent);
        }
        const outside = [];
        const grid = svg.querySelector('[data-plot]');
        if (grid) {
            const [x0, y0, x1, y1] = grid.getAttribute('data-plot').split(' ').map(Number);
            svg.querySelectorAll('circle').forEach(c => {
                const x = Number(c.getAttribute('cx')), y = Number(c.getAttribute('cy'));
                if (x < x0 - 0.5 || x > x1 + 0.5 || y < y0 - 0.5 || y > y1 + 0.5) outside.push(x + ',' + y);
            });
        }
        out.push({
            chart: (svg.closest('[id]') || {}).id + ' ' + (svg.getAttribute('aria-label') || ''),
            smallest: Math.min(...sizes),
            smallest_box: Math.min(...rects.map(r => r.height)),
            overlaps, outside, clipped,
        });
    });
    return out;
"#;

/// Checks every chart on the current report page; returns how many it checked.
async fn check_charts(b: &Browser, width: u32) -> usize {
    let charts = b.script(CHART_CHECK).await;
    let charts = charts.as_array().cloned().unwrap_or_default();
    for c in &charts {
        let name = c["chart"].as_str().unwrap_or_default();
        let smallest = c["smallest"].as_f64().unwrap_or(0.0);
        println!(
            "{width} px · {name}: smallest text {smallest:.1} px (box {:.1} px)",
            c["smallest_box"].as_f64().unwrap_or(0.0)
        );
        if width >= 1280 {
            assert!(
                smallest >= 11.0,
                "{name}: chart text is {smallest:.1} px at {width} px"
            );
        }
        assert_eq!(
            c["overlaps"],
            Value::Array(vec![]),
            "{name}: labels overlap"
        );
        assert_eq!(
            c["clipped"],
            Value::Array(vec![]),
            "{name}: labels cut off at the chart's edge"
        );
        assert_eq!(
            c["outside"],
            Value::Array(vec![]),
            "{name}: points outside the axes"
        );
    }
    charts.len()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn caregivers_read_plain_words_and_legible_charts_while_therapists_keep_model_quality() {
    let server = Server::start_demo().await;
    let linked = server
        .creds
        .patients
        .iter()
        .find(|p| p.caregiver_linked)
        .expect("a patient linked to the caregiver")
        .clone();
    server.wait_for_model(&linked.patient_id).await;
    let report = format!("/patients/{}/report", linked.patient_id);
    let b = Browser::launch().await;

    login(&b, &server, "caregiver").await;
    for width in [1280, 800] {
        b.set_window(width, 1000).await;
        let (problems, read) = crawl(&b, &server).await;
        println!("{width} px: read {read:?}");
        assert!(
            read.contains(&report) && read.contains(&format!("/patients/{}", linked.patient_id)),
            "the crawl reached the patient page and the report: {read:?}"
        );
        assert!(
            problems.is_empty(),
            "jargon on caregiver pages at {width} px:\n{}",
            problems.join("\n")
        );

        open(&b, &server, &format!("/patients/{}", linked.patient_id)).await;
        b.screenshot(&shot(&format!("reports-caregiver-patient-{width}")))
            .await;
        open(&b, &server, &report).await;
        assert!(
            b.find_all("#quality").await.is_empty(),
            "the model-quality section is for therapists"
        );
        let statements = b
            .script(
                "return Array.from(document.querySelectorAll('.statements.dislikes .statement')).map(e => e.textContent);",
            )
            .await;
        for s in statements.as_array().cloned().unwrap_or_default() {
            let s = s.as_str().unwrap_or_default();
            assert!(
                s.starts_with("dislikes") || s.starts_with("avoids"),
                "a dislike that reads as one: {s}"
            );
        }
        // Every group card draws a trend of two weeks or more, or says why it cannot.
        let cards = b
            .script(
                "return Array.from(document.querySelectorAll('.group-card')).map(c => [c.querySelector('h3').textContent, \
                 c.querySelectorAll('svg circle').length, (c.querySelector('.chart-empty') || {}).textContent || '']);",
            )
            .await;
        let cards = cards.as_array().cloned().unwrap_or_default();
        assert!(!cards.is_empty(), "group cards are drawn");
        for c in &cards {
            let (points, note) = (c[1].as_u64().unwrap_or(0), c[2].as_str().unwrap_or(""));
            assert!(
                points >= 2
                    || note.starts_with("Not enough weeks yet")
                    || (note.starts_with("No ") && note.ends_with("exercises yet.")),
                "{c}: a trend of at least two weeks or a note"
            );
        }
        let n = check_charts(&b, width).await;
        assert!(n >= 2, "the report draws its charts ({n})");
        b.screenshot(&shot(&format!("reports-caregiver-report-{width}")))
            .await;
    }
    logout(&b).await;

    login(&b, &server, "therapist").await;
    for width in [1280, 800] {
        b.set_window(width, 1000).await;
        open(&b, &server, &report).await;
        let quality = b.text_of("#quality").await;
        assert!(
            quality.contains("for therapists") && quality.contains("How far to trust"),
            "the section says what it is for: {quality}"
        );
        let axis = b
            .script("return document.querySelector('#chart-prediction svg').getAttribute('aria-label') + ' / ' + document.querySelector('#chart-prediction desc').textContent;")
            .await;
        assert!(
            axis.as_str().is_some_and(|a| a.contains("minutes")),
            "prediction errors are in minutes: {axis}"
        );
        assert!(!quality.contains("s²"), "{quality}");
        let ticks = b
            .script(
                "return Array.from(document.querySelectorAll('#chart-prediction .y-tick')).map(t => Number(t.textContent));",
            )
            .await;
        let top = ticks
            .as_array()
            .and_then(|t| t.last())
            .and_then(Value::as_f64)
            .unwrap_or(f64::INFINITY);
        assert!(
            top < 60.0,
            "errors in minutes stay below an hour (not s² up to 150 000): {ticks}"
        );
        check_charts(&b, width).await;
        b.screenshot(&shot(&format!("reports-therapist-report-{width}")))
            .await;
    }
    b.quit().await;
}
