//! The Boltzmann choice model P(a|s) ∝ exp(α·Q*(s,a)) (thesis §5.3): negative log-likelihood of
//! observed choices, the maximum-likelihood α, the baselines it is judged against (uniform
//! choice, option frequencies), and the Q* of observed choices that inference's diagnostics read.
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::catalogue::Catalogue;
use crate::error::Result;
use crate::features::DurationBucket;
use crate::observation::{Observation, check_observations};
use crate::planner::{Planner, PlannerOptions};
use crate::task::{Task, omega};
use crate::trajectory::Action;

/// NLL of the observed choices of one task.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TaskNll {
    /// Mean NLL per observed action (nats).
    pub mean_per_action: f64,
    /// Sum over the observed actions.
    pub sum: f64,
    /// Number of observed actions.
    pub actions: usize,
}

/// NLL of a set of observations under one model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NllReport {
    /// The α used.
    pub alpha: f64,
    /// Per task name.
    pub per_task: BTreeMap<String, TaskNll>,
    /// Over all observations.
    pub total: TaskNll,
}

/// Q* of the action kinds in one observed state: kinds are (group, variant, bucket) with the
/// number of catalogue options of that group and variant, then `stop` (Q = 0, one action).
#[derive(Debug, Clone)]
pub(crate) struct ChoiceQ {
    pub task: usize,
    pub q: Vec<f64>,
    pub log_mult: Vec<f64>,
    pub obs: usize,
}

/// Index of the observed action among the kinds listed in `kinds` order, plus stop last.
pub(crate) fn kind_index(
    catalogue: &Catalogue,
    kinds: &[(usize, usize, usize)],
    a: &Action,
) -> usize {
    match a {
        Action::Stop => kinds.len(),
        Action::Activity { option, bucket } => {
            let o = &catalogue.options()[*option];
            kinds
                .iter()
                .position(|&(g, v, b)| {
                    g == o.group.index() && v == o.variant.index() && b == bucket.index()
                })
                .unwrap_or(kinds.len())
        }
    }
}

/// The available (group, variant, bucket) kinds of a catalogue with their log multiplicities.
pub(crate) fn kinds(catalogue: &Catalogue) -> (Vec<(usize, usize, usize)>, Vec<f64>) {
    let mut k = Vec::new();
    let mut m = Vec::new();
    for g in catalogue.groups() {
        for v in catalogue.variants() {
            let n = catalogue
                .options()
                .iter()
                .filter(|o| o.group == g && o.variant == v)
                .count();
            for b in DurationBucket::ALL {
                k.push((g.index(), v.index(), b.index()));
                m.push((n as f64).ln());
            }
        }
    }
    (k, m)
}

/// Q* at every choice of one observation of task `ti`, from that task's planner.
pub(crate) fn observation_qs(
    catalogue: &Catalogue,
    p: &mut Planner,
    ti: usize,
    o: &Observation,
) -> Vec<ChoiceQ> {
    let (kinds, log_mult) = kinds(catalogue);
    let mut out = Vec::with_capacity(o.trajectory.choices().len());
    for c in o.trajectory.choices() {
        let qt = p.q_table(&c.state);
        let mut q: Vec<f64> = kinds.iter().map(|&(g, v, b)| qt.q[g][v][b]).collect();
        q.push(0.0);
        let mut lm = log_mult.clone();
        lm.push(0.0);
        out.push(ChoiceQ {
            task: ti,
            q,
            log_mult: lm,
            obs: kind_index(catalogue, &kinds, &c.action),
        });
    }
    out
}

/// NLL of one choice and, optionally, d/dα and d²/dα².
pub(crate) fn choice_terms(c: &ChoiceQ, alpha: f64) -> (f64, f64, f64) {
    let mut max = f64::NEG_INFINITY;
    for (q, m) in c.q.iter().zip(&c.log_mult) {
        max = max.max(alpha * q + m);
    }
    let (mut z, mut e1, mut e2) = (0.0, 0.0, 0.0);
    for (q, m) in c.q.iter().zip(&c.log_mult) {
        if *q == f64::NEG_INFINITY {
            continue;
        }
        let w = (alpha * q + m - max).exp();
        z += w;
        e1 += w * q;
        e2 += w * q * q;
    }
    let (e1, e2) = (e1 / z, e2 / z);
    let nll = max + z.ln() - alpha * c.q[c.obs];
    (nll, e1 - c.q[c.obs], e2 - e1 * e1)
}

/// The α ≥ 0 maximising the likelihood (the NLL is convex in α).
pub(crate) fn fit_alpha(qs: &[ChoiceQ]) -> f64 {
    let deriv = |a: f64| {
        qs.iter().fold((0.0, 0.0), |(d, h), c| {
            let (_, d1, d2) = choice_terms(c, a);
            (d + d1, h + d2)
        })
    };
    if qs.is_empty() || deriv(0.0).0 >= 0.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while deriv(hi).0 < 0.0 && hi < 1e6 {
        lo = hi;
        hi *= 4.0;
    }
    let mut a = 0.5 * (lo + hi);
    for _ in 0..60 {
        let (d, h) = deriv(a);
        if d < 0.0 {
            lo = a;
        } else {
            hi = a;
        }
        let newton = if h > 0.0 { a - d / h } else { f64::NAN };
        a = if newton.is_finite() && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if hi - lo < 1e-9 * (1.0 + a) || d.abs() < 1e-10 {
            break;
        }
    }
    a
}

/// NLL report of choices at a given α.
pub(crate) fn report(qs: &[ChoiceQ], alpha: f64, tasks: &[Task]) -> NllReport {
    let mut per: BTreeMap<String, TaskNll> = BTreeMap::new();
    let mut total = TaskNll {
        mean_per_action: 0.0,
        sum: 0.0,
        actions: 0,
    };
    for c in qs {
        let (nll, _, _) = choice_terms(c, alpha);
        let e = per.entry(tasks[c.task].name.clone()).or_insert(TaskNll {
            mean_per_action: 0.0,
            sum: 0.0,
            actions: 0,
        });
        e.sum += nll;
        e.actions += 1;
        total.sum += nll;
        total.actions += 1;
    }
    for e in per.values_mut().chain(std::iter::once(&mut total)) {
        e.mean_per_action = if e.actions > 0 {
            e.sum / e.actions as f64
        } else {
            0.0
        };
    }
    NllReport {
        alpha,
        per_task: per,
        total,
    }
}

/// Q* at every choice of each of `obs` (pairs of task index and observation), in their order,
/// under θ and `k_of(task)`. One planner at a time: each holds tables of tens of MB on sessions
/// of short activities.
pub(crate) fn observations_qs(
    catalogue: &Catalogue,
    tasks: &[Task],
    theta: &[f64],
    k_of: impl Fn(&Task) -> f64,
    obs: &[(usize, &Observation)],
    opts: PlannerOptions,
) -> Result<Vec<Vec<ChoiceQ>>> {
    let mut per_obs: Vec<Vec<ChoiceQ>> = vec![Vec::new(); obs.len()];
    for (i, t) in tasks.iter().enumerate() {
        if !obs.iter().any(|(ti, _)| *ti == i) {
            continue;
        }
        let w = omega(theta, k_of(t), t);
        let mut p = Planner::new(catalogue, t.session_length_s, &w, opts)?;
        for (slot, &(ti, o)) in per_obs.iter_mut().zip(obs) {
            if ti == i {
                *slot = observation_qs(catalogue, &mut p, ti, o);
            }
        }
    }
    Ok(per_obs)
}

/// Boltzmann NLL of `observations` under θ and K (by task name; missing tasks use k = 1), at
/// `alpha`, or at the maximum-likelihood α on these observations when `None`.
pub fn boltzmann_nll(
    catalogue: &Catalogue,
    tasks: &[Task],
    theta: &[f64],
    k: &BTreeMap<String, f64>,
    observations: &[Observation],
    alpha: Option<f64>,
    opts: PlannerOptions,
) -> Result<NllReport> {
    let obs = check_observations(catalogue, tasks, observations)?;
    let k_of = |t: &Task| k.get(&t.name).copied().unwrap_or(1.0);
    let per_obs = observations_qs(catalogue, tasks, theta, k_of, &obs, opts)?;
    let qs: Vec<ChoiceQ> = per_obs.into_iter().flatten().collect();
    let a = alpha.unwrap_or_else(|| fit_alpha(&qs));
    Ok(report(&qs, a, tasks))
}

/// Mean NLL per action of choosing uniformly among all actions (every option × bucket, and stop).
pub fn uniform_nll(catalogue: &Catalogue, observations: &[Observation]) -> f64 {
    let n: usize = observations
        .iter()
        .map(|o| o.trajectory.choices().len())
        .sum();
    if n == 0 {
        return 0.0;
    }
    ((catalogue.len() * 4 + 1) as f64).ln()
}

/// Mean NLL per action on `test` of the option-frequency baseline: P(option, bucket) and
/// P(stop) proportional to their counts in `train` plus one (Laplace), ignoring the state.
pub fn frequency_nll(catalogue: &Catalogue, train: &[Observation], test: &[Observation]) -> f64 {
    let n = catalogue.len() * 4 + 1;
    let idx = |a: &Action| match a {
        Action::Stop => n - 1,
        Action::Activity { option, bucket } => option * 4 + bucket.index(),
    };
    let mut counts = vec![1.0; n];
    for o in train {
        for c in o.trajectory.choices() {
            counts[idx(&c.action)] += 1.0;
        }
    }
    let total: f64 = counts.iter().sum();
    let (mut sum, mut m) = (0.0, 0usize);
    for o in test {
        for c in o.trajectory.choices() {
            sum -= (counts[idx(&c.action)] / total).ln();
            m += 1;
        }
    }
    if m == 0 { 0.0 } else { sum / m as f64 }
}
