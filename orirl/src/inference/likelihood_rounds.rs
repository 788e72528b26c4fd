//! The likelihood phase (the default estimator): maximises the Boltzmann likelihood of the
//! observed choices over θ′ and K in rounds. Each round re-plans the optimal continuations (ψ)
//! under the current ω, and with them fixed Q* = ω·ψ is linear and the choice likelihood
//! concave: it is refitted by L-BFGS, finished by Newton's method when L-BFGS is slow. The first
//! round from θ = 0 uses the myopic ψ = φ(s′). The round with the best training NLL is kept.
use std::time::Instant;

use super::job::{Estimate, Job};
use super::result::{IterationRecord, Progress};
use super::settings::{Estimator, Settings};
use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::features::{Counts, DurationBucket, N_FEATURES, add_phi};
use crate::likelihood::{kind_index, kinds};
use crate::mnl::{MnlChoice, mnl_objective, mnl_objective_hessian};
use crate::newton::newton;
use crate::observation::Observation;
use crate::optimize::lbfgs;
use crate::planner::{ActionFeatures, Planner};

/// L-BFGS steps of a likelihood round before Newton takes over (see [`fit`]).
const LBFGS_STEPS: usize = 60;

/// Training-NLL gain per action below which a round settles: 1e-3, and in a fit from an earlier
/// model after its second refit [`WARM_NOISE`]. There re-planning moves the training NLL up and
/// down by 1–10 nats (0.002–0.01 per choice on a month of sessions) without trend, so a smaller
/// gain is that noise, not progress, and the round that would confirm it mostly came out worse
/// and was not kept. From a far start (another patient's model) the gains stay larger.
const SETTLED: f64 = 1e-3;
const WARM_NOISE: f64 = 5e-3;

/// Runs the likelihood rounds from `est` (θ = 0, K = 1, or the max-margin solution at its fitted
/// α when warm-starting) and leaves the best round's θ, K in `est` and its α in `alpha`.
pub(super) fn run(
    job: &mut Job<'_>,
    est: &mut Estimate,
    alpha: &mut f64,
    progress: &mut dyn FnMut(Progress),
) -> Result<()> {
    let settings = job.settings;
    let nt = job.tasks.len();
    let t0 = Instant::now();
    // Start at zero, or at the max-margin solution at its fitted α (α is absorbed into θ, K).
    let warm = settings.likelihood_warm_start || job.warm;
    let mut z: Vec<f64> = if warm {
        let a0 = if *alpha > 0.0 { *alpha } else { 1.0 };
        est.theta
            .iter()
            .zip(&job.scale)
            .map(|(t, s)| a0 * t * s)
            .chain(est.k.iter().map(|v| a0 * v))
            .collect()
    } else {
        vec![0.0; N_FEATURES]
            .into_iter()
            .chain(std::iter::repeat_n(1.0, nt))
            .collect()
    };
    let mut best: Option<(f64, Vec<f64>, Vec<f64>, f64)> = None;
    let first = est.records.len();
    // The Cholesky factor of the first refit's Hessian (of the first after the myopic round),
    // the later refits' preconditioner: their data change little between rounds.
    let mut curvature: Option<Vec<f64>> = None;
    for round in 0..=settings.likelihood_iterations {
        progress(Progress {
            iteration: est.records.len() + 1,
            max_iterations: job.max_total,
        });
        let th: Vec<f64> = z[..N_FEATURES]
            .iter()
            .zip(&job.scale)
            .map(|(t, s)| t / s)
            .collect();
        let kk = z[N_FEATURES..].to_vec();
        // Per task: Q* at its choices (the round's diagnostics), then, unless this is the last
        // round, ψ at its choices for the refit (computed while its planner is at hand, so
        // wasted only in a round that turns out settled, unless it is the kept one and the
        // job keeps its data for the posterior).
        // From θ = 0 the first continuations (plans under ω = R alone) say little about the
        // patient, so the first round fits the myopic model Q ≈ ω·φ(s′) to get a sensible
        // start; every later round uses the optimal continuations.
        let myopic = round == 0 && !warm;
        let diagnose = round > 0 || first == 0;
        let refit = round < settings.likelihood_iterations;
        let mut per_obs = vec![Vec::new(); job.obs.len()];
        let mut data_per_obs: Vec<Vec<MnlChoice>> = Vec::new();
        data_per_obs.resize_with(job.obs.len(), Vec::new);
        job.each_planner(&th, &kk, |job, ti, p| {
            if diagnose {
                job.qs_of(ti, p, &mut per_obs);
            }
            if refit {
                for (slot, &(t, o)) in data_per_obs.iter_mut().zip(&job.obs) {
                    if t == ti {
                        *slot = observation_data(job, p, ti, o, myopic);
                    }
                }
            }
        })?;
        let mut settled = false;
        // Whether this round's model is the best so far and its data (ψ at its continuations)
        // are the posterior's at it (not the myopic ψ), to keep when the job asks for them.
        let mut keep = false;
        if diagnose {
            let rep = job.diagnostics(per_obs);
            let total = rep.total.sum;
            // Settled: the training NLL no longer improves by 0.001 per action.
            // From an earlier model (already past the myopic start) one refit can settle it, but
            // only one that did not make it worse: re-planning under the refitted ω can cost
            // likelihood at first, and stopping there kept the start itself (a first job's
            // model was then its 35-session prediction rung, blind to the last 5 sessions).
            let gain = if job.warm && round >= 2 {
                WARM_NOISE
            } else {
                SETTLED
            };
            settled = best.as_ref().is_some_and(|b| {
                b.0 - total < gain * rep.total.actions.max(1) as f64
                    && (round > 1 || (job.warm && total <= b.0))
            });
            if best.as_ref().is_none_or(|b| total < b.0) {
                best = Some((total, th.clone(), kk.clone(), rep.alpha));
                // The earlier best round's data no longer describe the kept model.
                est.choices = None;
                keep = job.keep_choices && refit && !myopic;
            }
            est.records.push(IterationRecord {
                iteration: est.records.len(),
                phase: Estimator::Likelihood,
                theta: th,
                k: job.k_map(&kk),
                nll: rep,
                mse_to_final: 0.0,
                constraints: 0,
            });
        }
        let data: Vec<MnlChoice> = data_per_obs.into_iter().flatten().collect();
        if round == settings.likelihood_iterations || settled {
            if keep {
                est.choices = Some(data);
            }
            break;
        }
        let before = z.clone();
        if myopic || curvature.is_none() {
            curvature = factored_hessian(settings, &data, nt, &z);
        }
        let (znew, ok) = fit(
            settings,
            &data,
            nt,
            z,
            est.records.len(),
            curvature.as_deref(),
        )?;
        if myopic {
            curvature = None;
        }
        if keep {
            est.choices = Some(data);
        }
        // Beyond a forced cap, an unconverged fit still improved the likelihood; keep it and say so.
        est.status = if ok {
            "Solved".into()
        } else {
            "MaxIterations (likelihood fit stopped at its cap)".into()
        };
        z = znew;
        let change = z
            .iter()
            .zip(&before)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if change < 1e-5 {
            break;
        }
    }
    if let Some(b) = best {
        est.theta = b.1;
        est.k = b.2;
        *alpha = b.3;
    }
    job.timings.likelihood_ms += t0.elapsed().as_secs_f64() * 1e3;
    Ok(())
}

/// ψ of every action kind at every choice of one observation (of task `ti`, planned by `p`),
/// under the current continuations (or the myopic ψ = φ(s′)): with them fixed, Q* = ω·ψ is
/// linear and the choice likelihood concave.
fn observation_data(
    job: &Job<'_>,
    p: &mut Planner,
    ti: usize,
    o: &Observation,
    myopic: bool,
) -> Vec<MnlChoice> {
    let (catalogue, scale) = (job.catalogue, &job.scale);
    let (kind_list, mut log_mult) = kinds(catalogue);
    log_mult.push(0.0);
    let r = job.tasks[ti].reward();
    let mut data = Vec::with_capacity(o.trajectory.choices().len());
    for c in o.trajectory.choices() {
        let af = if myopic {
            myopic_features(catalogue, &c.state)
        } else {
            p.action_features(&c.state)
        };
        let observed = kind_index(catalogue, &kind_list, &c.action);
        data.push(MnlChoice::of_features(
            ti,
            &af,
            &r,
            scale,
            log_mult.clone(),
            observed,
        ));
    }
    data
}

/// One round's fit from `z`: L-BFGS first (cheap steps, and enough on well-conditioned data),
/// preconditioned by `curvature` (the factored Hessian of an earlier round, see `run`: plain
/// L-BFGS took 23–33 evaluations a round on a month of sessions, preconditioned 7–9); where it
/// has not converged within [`LBFGS_STEPS`] (long histories make the problem badly
/// conditioned), Newton steps finish from its point. A cap of 0 or 1 is kept as is, so that it
/// deterministically forces a failure ([`Error::Solver`] at iteration `iteration`). Returns the
/// new z and whether the fit converged.
fn fit(
    settings: &Settings,
    data: &[MnlChoice],
    n_tasks: usize,
    z: Vec<f64>,
    iteration: usize,
    curvature: Option<&[f64]>,
) -> Result<(Vec<f64>, bool)> {
    let ridge = settings.ridge;
    let cap = settings.solver_max_iter as usize;
    let objective = |x: &[f64], g: &mut [f64]| mnl_objective(data, n_tasks, ridge, x, g);
    // Not under a forced cap of 0 or 1: one preconditioned step may already converge.
    let curvature = curvature.filter(|_| cap > 1);
    let (z1, converged) = lbfgs(objective, z, cap.min(LBFGS_STEPS), 1e-5, curvature);
    let (znew, ok) = if converged || cap <= 1 {
        (z1, converged)
    } else {
        newton(
            |x, g, h| mnl_objective_hessian(data, n_tasks, ridge, x, g, h),
            z1,
            cap,
            1e-10,
        )
    };
    if !ok && cap <= 1 {
        return Err(Error::Solver {
            status: "MaxIterations".into(),
            iteration,
        });
    }
    Ok((znew, ok))
}

/// The Cholesky factor of the refit objective's Hessian at `z` (`None` if not positive definite).
fn factored_hessian(
    settings: &Settings,
    data: &[MnlChoice],
    n_tasks: usize,
    z: &[f64],
) -> Option<Vec<f64>> {
    let n = z.len();
    let (mut g, mut h) = (vec![0.0; n], vec![0.0; n * n]);
    mnl_objective_hessian(data, n_tasks, settings.ridge, z, &mut g, Some(&mut h));
    crate::newton::cholesky(&mut h, n).then_some(h)
}

/// ψ = φ(s′) of every action kind (no continuation), for the first likelihood round.
fn myopic_features(catalogue: &Catalogue, s: &Counts) -> Vec<ActionFeatures> {
    let mut out = Vec::with_capacity(64);
    for g in catalogue.groups() {
        for v in catalogue.variants() {
            for b in DurationBucket::ALL {
                let mut psi = [0.0; N_FEATURES];
                add_phi(s, g, v, b, b.representative_seconds(), 1.0, &mut psi);
                out.push(ActionFeatures {
                    group: g,
                    variant: v,
                    bucket: b,
                    q: 0.0,
                    psi,
                });
            }
        }
    }
    out
}
