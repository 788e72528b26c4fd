//! The patient page's "Next session to schedule" card (therapists): the suggestion in words
//! and a bar chart of each advice set's expected narrowing of the model's uncertainty.
use crate::charts::bars::{Bar, bar_chart};
use crate::service::teaching::NextAdviceView;

/// The chart of every advice set's expected narrowing (percent), the suggestion's first.
pub fn next_advice_chart(view: &NextAdviceView) -> String {
    if view.advice.is_empty() {
        return String::new();
    }
    let bars: Vec<Bar> = view
        .advice
        .iter()
        .map(|a| Bar {
            label: if a.schedulable {
                a.title.clone()
            } else {
                format!("{} (no running goal)", a.title)
            },
            value: 100.0 * a.sd_shrink,
            value_label: format!("{:.0} %", 100.0 * a.sd_shrink),
        })
        .collect();
    bar_chart(
        "What one more session would teach",
        "how much one more session under each advice set is expected to narrow the model's uncertainty about motivation and liked body parts",
        &bars,
        ("", "narrows the uncertainty more ▶"),
    )
}
