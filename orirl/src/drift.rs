//! Drift: has the patient's behaviour changed recently? (issue 16, thesis §1: preferences shift
//! over weeks.)
//!
//! The check holds out the `held_out` most recent sessions and fits two models on what precedes
//! them: the *whole history* and the *recent window* (the sessions of the last
//! `window_days` days before the held-out ones, at least `min_window` and at most `max_window`
//! sessions). Each predicts the held-out choices at its own fitted α. A patient who has not
//! changed is predicted better by the whole history (more data, same behaviour), so the window
//! winning is evidence of a change; it is *significant* when the window's gain in mean held-out
//! NLL per choice is at least `min_gain` nats and `z` standard errors (the per-choice paired
//! differences). The thresholds are calibrated on simulated stable patients (tests/drift.rs):
//! a stable patient is flagged in fewer than 5 % of runs.
//!
//! When significant, the check also says since when: the session τ (no later than the window's
//! start) maximising Σ_{s ≥ τ} [NLL_whole(s) − NLL_window(s)] over the sessions before the window
//! (a CUSUM of the two models' per-session log-likelihood ratio). It then fits the *recent model*
//! on the sessions from τ on (held-out ones included: they are the newest evidence) — the model
//! rankings use while the change stands — and the *before model* on the sessions before τ, and
//! lists the behavioural contrasts ([`crate::contrasts`]) that moved between the two, with the
//! observed shares of activities where a share exists (groups, standing).
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::catalogue::Catalogue;
use crate::contrasts::Contrasts;
use crate::error::{Error, Result};
use crate::features::{DurationBucket, Group, N_FEATURES, Variant};
use crate::inference::{InferenceResult, Observation, Settings, infer, infer_from};
use crate::likelihood::{choice_terms, observations_qs};
use crate::observation::check_observations;
use crate::task::Task;

/// The check's window and thresholds; [`Default`] is what the server runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DriftSettings {
    /// Most recent sessions held out to judge the two models on (default 5).
    pub held_out: usize,
    /// The window is the sessions of this many days before the held-out ones (default 21).
    pub window_days: f64,
    /// At least this many sessions in the window, however sparse the sessions (default 8): a
    /// 54-feature fit on fewer predicts too poorly to win against any history.
    pub min_window: usize,
    /// At most this many (default 12): when sessions are dense, three weeks would hold so many
    /// that a change would take weeks to dominate the window.
    pub max_window: usize,
    /// Sessions older than the window the whole history must hold for a comparison to mean
    /// anything (default 8).
    pub min_older: usize,
    /// Least gain of the window in mean held-out NLL per choice (nats) (default 0.1).
    pub min_gain: f64,
    /// Least gain in standard errors of the per-choice differences (default 1.0). Not a normal
    /// quantile: under no change the gain is far below zero (the window has less data), so the
    /// thresholds are set on simulated stable patients, where neither is approached.
    pub z: f64,
    /// A contrast is listed as changed when it moved by at least this (reward units, default 0.5).
    pub min_change: f64,
}

impl Default for DriftSettings {
    fn default() -> Self {
        DriftSettings {
            held_out: 5,
            window_days: 21.0,
            min_window: 8,
            max_window: 12,
            min_older: 8,
            min_gain: 0.1,
            z: 1.0,
            min_change: 0.5,
        }
    }
}

impl DriftSettings {
    /// Sessions a check needs before it tests anything: the held-out ones, the least window and
    /// the least older history.
    pub fn sessions_needed(&self) -> usize {
        self.held_out + self.min_window + self.min_older
    }
}

/// One contrast that moved between the sessions before the change and those since.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContrastChange {
    /// `group.<g>`, `standing`, `repetition`, `duration.<d>` or `session_length`.
    pub key: String,
    /// The contrast under the before model (reward units).
    pub before: f64,
    /// The contrast under the recent model.
    pub recent: f64,
    /// Share of activities of this kind before τ (groups and standing only).
    pub share_before: Option<f64>,
    /// Share of activities of this kind since τ.
    pub share_recent: Option<f64>,
}

/// The model fitted on the sessions since the change (what rankings use while it stands).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecentModel {
    /// θ in SPEC units.
    pub theta: Vec<f64>,
    /// K by task name (tasks without recent sessions: the whole history's K).
    pub k: BTreeMap<String, f64>,
    /// Fitted α.
    pub alpha: f64,
    /// Sessions it learned from (the newest ones).
    pub sessions: usize,
}

/// What a drift check found (stored with a model version).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriftCheck {
    /// Whether the history was long enough to compare anything.
    pub tested: bool,
    /// Sessions held out (the newest).
    pub held_out_sessions: usize,
    /// Choices in them.
    pub held_out_choices: usize,
    /// Sessions in the window (just before the held-out ones).
    pub window_sessions: usize,
    /// Sessions the whole-history model learned from (all but the held-out ones).
    pub history_sessions: usize,
    /// Mean held-out NLL per choice of the whole-history model (nats).
    pub whole_nll: Option<f64>,
    /// Mean held-out NLL per choice of the window model.
    pub window_nll: Option<f64>,
    /// `whole_nll − window_nll`: positive when the window predicts the newest choices better.
    pub gain: Option<f64>,
    /// The gain in standard errors.
    pub z: Option<f64>,
    /// Whether the change is significant (gain ≥ `min_gain` and z ≥ `z`).
    pub significant: bool,
    /// Index (0-based, oldest first) of the first session of the changed behaviour, when significant.
    pub since_session: Option<usize>,
    /// The contrasts that moved, largest change first, when significant.
    pub changes: Vec<ContrastChange>,
    /// The model of the sessions since the change, when significant.
    pub recent: Option<RecentModel>,
    /// The settings it ran with.
    pub settings: DriftSettings,
    /// What it found, in words (for logs and diagnostics).
    pub reason: String,
}

impl DriftCheck {
    /// A check that compared nothing, with why.
    pub fn untested(settings: DriftSettings, reason: String) -> DriftCheck {
        DriftCheck {
            tested: false,
            held_out_sessions: 0,
            held_out_choices: 0,
            window_sessions: 0,
            history_sessions: 0,
            whole_nll: None,
            window_nll: None,
            gain: None,
            z: None,
            significant: false,
            since_session: None,
            changes: vec![],
            recent: None,
            settings,
            reason,
        }
    }

    /// The model rankings should use: the recent model when the change is significant, else
    /// `whole` (the whole-history model). The rule, written once.
    pub fn ranking_model<'a>(&'a self, whole: &'a InferenceResult) -> RankingModel<'a> {
        match self.recent.as_ref().filter(|_| self.significant) {
            Some(r) => RankingModel {
                theta: &r.theta,
                k: &r.k,
                alpha: r.alpha,
                drift_aware: true,
            },
            None => RankingModel {
                theta: &whole.theta,
                k: &whole.k,
                alpha: whole.alpha,
                drift_aware: false,
            },
        }
    }
}

/// The θ, K and α rankings use ([`DriftCheck::ranking_model`]).
#[derive(Debug, Clone, Copy)]
pub struct RankingModel<'a> {
    /// θ in SPEC units.
    pub theta: &'a [f64],
    /// K by task name.
    pub k: &'a BTreeMap<String, f64>,
    /// α.
    pub alpha: f64,
    /// Whether it is the recent model (a significant change).
    pub drift_aware: bool,
}

impl RankingModel<'_> {
    /// k of a task (1 when the model has none).
    pub fn k_of(&self, task: &str) -> f64 {
        self.k.get(task).copied().unwrap_or(1.0)
    }
}

/// The window's size: the sessions of the last `window_days` days before the held-out ones
/// (`days[i]`: session i's day, any origin, oldest first), clamped to `[min_window, max_window]`;
/// `max_window` without days.
pub fn window_size(s: &DriftSettings, days: Option<&[f64]>, held_from: usize) -> usize {
    let by_days = days.map_or(s.max_window, |d| {
        let end = d[held_from];
        d[..held_from]
            .iter()
            .filter(|&&x| x > end - s.window_days)
            .count()
    });
    by_days.clamp(s.min_window, s.max_window)
}

/// A model of the check's history that the caller has (see [`check`]): a model of the sessions
/// before the held-out ones, or of fewer of them, learned from θ = 0 or from a model that saw
/// none of the held-out sessions.
#[derive(Debug, Clone, Copy)]
pub struct HistoryFit<'a> {
    /// The model (its `sessions` first sessions are what it learned from).
    pub model: &'a InferenceResult,
    /// When `model` learned from every session before the held-out ones: its per-choice NLL on
    /// each held-out session ([`choice_nlls`] of those sessions), when the caller already
    /// computed them (a job's shadow check judges that model on the same sessions).
    pub held_out: Option<&'a [Vec<f64>]>,
}

/// Runs the drift check on `observations` (oldest first); `days`, when given, holds each
/// session's day (fractional days, any origin) and sets the window by time. `history_fit`, when
/// the caller has it, is a model of the sessions before the `held_out` newest or of fewer of
/// them (its `sessions` first ones), learned with these settings from θ = 0 or from a model
/// that saw none of the held-out sessions. A model of all of them is the check's whole-history
/// model (a job's shadow candidate is), used instead of fitting them again; a model of fewer
/// (a first job's last prediction rung) is where that fit starts, as the shadow candidate
/// starts from an earlier one. Its held-out NLLs, when given, are not computed again.
pub fn check(
    settings: &Settings,
    drift: &DriftSettings,
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &[Observation],
    days: Option<&[f64]>,
    history_fit: Option<HistoryFit<'_>>,
) -> Result<DriftCheck> {
    if let Some(d) = days {
        if d.len() != observations.len() {
            return Err(Error::invalid("days", "one day per session"));
        }
        if d.iter().any(|x| !x.is_finite()) || d.windows(2).any(|w| w[1] < w[0]) {
            return Err(Error::invalid("days", "finite and oldest first"));
        }
    }
    check_observations(catalogue, tasks, observations)?;
    let n = observations.len();
    let h = drift.held_out;
    let need = drift.sessions_needed();
    if h == 0 || n < need {
        return Ok(DriftCheck::untested(
            *drift,
            format!("{n} sessions: a drift check needs at least {need}"),
        ));
    }
    let held_from = n - h;
    let w = window_size(drift, days, held_from).min(held_from - drift.min_older);
    let window_from = held_from - w;
    let (history, test) = observations.split_at(held_from);
    // Cold, or (`history_fit`) started from a model of fewer of the same sessions. Not from the
    // job's current model: it saw the held-out sessions, and a fit started there keeps some of
    // what it knew of them (0.025 nats per choice better held out in a server test), hiding the
    // change the check looks for. Nor the window from the whole
    // history's model: the likelihood rounds stop once the training NLL settles, near where
    // they start, so the window stays the whole history's (back_lover's swap in tests/drift.rs
    // went from flagged to a gain of 0.007).
    // With the whole model given, its held-out NLLs as the caller scored them, when they are
    // of these sessions' choices (one per choice of each).
    let (whole, whole_held_out) = match history_fit.filter(|f| f.model.sessions <= history.len()) {
        Some(f) if f.model.sessions == history.len() => (f.model.clone(), f.held_out),
        Some(f) => {
            let fit = infer_from(settings, catalogue, tasks, history, f.model, &mut |_| {})?;
            (fit, None)
        }
        None => (
            infer(settings, catalogue, tasks, history, &mut |_| {})?,
            None,
        ),
    };
    let whole_held_out = whole_held_out.filter(|h| {
        h.len() == test.len()
            && h.iter()
                .zip(test)
                .all(|(n, o)| n.len() == o.trajectory.choices().len())
    });
    let window = infer(
        settings,
        catalogue,
        tasks,
        &history[window_from..],
        &mut |_| {},
    )?;
    let opts = settings.planner;
    let scored =
        |r: &InferenceResult, obs: &[Observation]| choice_nlls(catalogue, tasks, r, obs, opts);
    // Paired per-choice differences on the held-out sessions.
    let mut diffs = Vec::new();
    let (mut sw, mut sr) = (0.0, 0.0);
    let whole_test = match whole_held_out {
        Some(h) => h.to_vec(),
        None => scored(&whole, test)?,
    };
    for (a, b) in whole_test.iter().zip(&scored(&window, test)?) {
        for (x, y) in a.iter().zip(b) {
            sw += x;
            sr += y;
            diffs.push(x - y);
        }
    }
    let m = diffs.len();
    let mut out = DriftCheck {
        tested: true,
        held_out_sessions: h,
        held_out_choices: m,
        window_sessions: w,
        history_sessions: held_from,
        ..DriftCheck::untested(*drift, String::new())
    };
    if m < 2 {
        out.reason = "the newest sessions hold too few choices to compare".into();
        return Ok(out);
    }
    let mean = diffs.iter().sum::<f64>() / m as f64;
    let var = diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (m - 1) as f64;
    let se = (var / m as f64).sqrt().max(1e-12);
    let z = mean / se;
    out.whole_nll = Some(sw / m as f64);
    out.window_nll = Some(sr / m as f64);
    out.gain = Some(mean);
    out.z = Some(z);
    out.significant = mean >= drift.min_gain && z >= drift.z;
    if !out.significant {
        out.reason = format!(
            "no significant change: the last {w} sessions predict the newest {h} at {:.3} nats per choice, the whole history at {:.3} (gain {mean:.3}, z {z:.2})",
            sr / m as f64,
            sw / m as f64
        );
        return Ok(out);
    }
    // Since when: the CUSUM of the per-session log-likelihood ratio over the sessions before
    // the window (the window itself is the recent model's by construction).
    let mut best = (0.0, window_from);
    let mut acc = 0.0;
    let older = &observations[..window_from];
    let (whole_older, window_older) = (scored(&whole, older)?, scored(&window, older)?);
    for t in (0..window_from).rev() {
        acc += whole_older[t].iter().sum::<f64>() - window_older[t].iter().sum::<f64>();
        if acc > best.0 {
            best = (acc, t);
        }
    }
    // Keep enough sessions before τ to fit what the patient did then.
    let tau = best.1.max(drift.min_older.min(window_from));
    let recent_obs = &observations[tau..];
    let recent = infer(settings, catalogue, tasks, recent_obs, &mut |_| {})?;
    let before = infer(
        settings,
        catalogue,
        tasks,
        &observations[..tau],
        &mut |_| {},
    )?;
    out.changes = changes(
        drift,
        catalogue,
        &before,
        &recent,
        &observations[..tau],
        recent_obs,
    );
    let mut k = whole.k.clone();
    k.extend(
        recent
            .k
            .clone()
            .into_iter()
            .filter(|(t, _)| recent_obs.iter().any(|o| &o.task == t)),
    );
    out.recent = Some(RecentModel {
        theta: recent.theta.clone(),
        k,
        alpha: recent.alpha,
        sessions: recent_obs.len(),
    });
    out.since_session = Some(tau);
    out.reason = format!(
        "changed since session {}: the last {w} sessions predict the newest {h} at {:.3} nats per choice, the whole history at {:.3} (gain {mean:.3}, z {z:.2})",
        tau + 1,
        sr / m as f64,
        sw / m as f64
    );
    Ok(out)
}

/// Per-choice NLL of each of `obs` under the model `r` at its α (none for a session of an
/// unknown task): what the check compares its two models on.
pub fn choice_nlls(
    catalogue: &Catalogue,
    tasks: &[Task],
    r: &InferenceResult,
    obs: &[Observation],
    opts: crate::planner::PlannerOptions,
) -> Result<Vec<Vec<f64>>> {
    let known: Vec<(usize, usize, &Observation)> = obs
        .iter()
        .enumerate()
        .filter_map(|(i, o)| Some((i, tasks.iter().position(|t| t.name == o.task)?, o)))
        .collect();
    let pairs: Vec<(usize, &Observation)> = known.iter().map(|&(_, ti, o)| (ti, o)).collect();
    let qs = observations_qs(
        catalogue,
        tasks,
        &r.theta,
        |t| r.k_of(&t.name),
        &pairs,
        opts,
    )?;
    let mut out = vec![Vec::new(); obs.len()];
    for (&(i, _, _), q) in known.iter().zip(qs) {
        out[i] = q.iter().map(|c| choice_terms(c, r.alpha).0).collect();
    }
    Ok(out)
}

/// Share of activities in `obs` that `pick` selects (None without activities).
fn share(obs: &[Observation], pick: impl Fn(Group, Variant) -> bool) -> Option<f64> {
    let (mut hit, mut all) = (0usize, 0usize);
    for o in obs {
        for s in &o.trajectory.steps {
            all += 1;
            hit += pick(s.group, s.variant) as usize;
        }
    }
    (all > 0).then(|| hit as f64 / all as f64)
}

/// The contrasts that moved by at least `min_change`, largest first.
fn changes(
    drift: &DriftSettings,
    _catalogue: &Catalogue,
    before: &InferenceResult,
    recent: &InferenceResult,
    before_obs: &[Observation],
    recent_obs: &[Observation],
) -> Vec<ContrastChange> {
    let arr = |t: &[f64]| -> [f64; N_FEATURES] { std::array::from_fn(|i| t[i]) };
    let (a, b) = (
        Contrasts::of(&arr(&before.theta)),
        Contrasts::of(&arr(&recent.theta)),
    );
    let mut out = Vec::new();
    let mut push = |key: String, x: f64, y: f64, pick: Option<&dyn Fn(Group, Variant) -> bool>| {
        if (y - x).abs() >= drift.min_change {
            out.push(ContrastChange {
                key,
                before: x,
                recent: y,
                share_before: pick.and_then(|p| share(before_obs, p)),
                share_recent: pick.and_then(|p| share(recent_obs, p)),
            });
        }
    };
    for g in Group::ALL {
        let pick = move |gg: Group, _: Variant| gg == g;
        push(
            format!("group.{}", g.as_str()),
            a.appeal(g),
            b.appeal(g),
            Some(&pick),
        );
    }
    let standing = |_: Group, v: Variant| v == Variant::Standing;
    push("standing".into(), a.standing, b.standing, Some(&standing));
    push("repetition".into(), a.repetition, b.repetition, None);
    for d in DurationBucket::ALL {
        push(
            format!("duration.{}", d.as_str()),
            a.duration_of(d),
            b.duration_of(d),
            None,
        );
    }
    push(
        "session_length".into(),
        a.session_length,
        b.session_length,
        None,
    );
    out.sort_by(|x, y| {
        (y.recent - y.before)
            .abs()
            .total_cmp(&(x.recent - x.before).abs())
    });
    out
}
