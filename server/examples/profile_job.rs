//! Times one patient's inference job on a copy of a real database, phase by phase: the final
//! fit alone, then the whole job (shadow check, prediction experiment, final fit, uncertainty
//! and next-session figures, drift check) without and with the previous version to start from,
//! with the shadow candidate's and the final fit's rounds and the uncertainty phase's split
//! (the Laplace posterior from the model and from the previous version's mode, next-session
//! figures).
//! `bench-jobs` keeps its database when `BENCH_JOBS_KEEP` names a file to copy it to.
//! `REPEAT=N` runs the nightly job N more times first, so that a profiler's samples are mostly
//! of that job.
//!
//! ```sh
//! cargo run --release -p server --example profile_job -- <db file> <patient id> [points]
//! ```
use std::time::Instant;

use server::inference::{JobSettings, engine};

#[tokio::main(flavor = "current_thread")]
async fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [db, patient, rest @ ..] = args.as_slice() else {
        anyhow::bail!("usage: profile_job <db file> <patient id> [prediction points]");
    };
    let mut job = JobSettings::default();
    if let Some(p) = rest.first() {
        job.prediction_points = p.parse()?;
    }
    let patient: server::domain::PatientId = patient.parse()?;
    let pool = server::db::connect(std::path::Path::new(db)).await?;
    let mut conn = pool.acquire().await?;
    let t = Instant::now();
    let input = engine::load_input(&mut conn, patient).await?;
    let decisions: usize = input
        .sessions
        .iter()
        .map(|(_, o)| o.trajectory.steps.len())
        .sum();
    println!(
        "loaded {} sessions ({decisions} decisions, {} tasks) in {:.2?}",
        input.sessions.len(),
        input.tasks.len(),
        t.elapsed()
    );
    let settings = engine::settings(&job)?;
    let observations: Vec<_> = input.sessions.iter().map(|(_, o)| o.clone()).collect();
    let t = Instant::now();
    let result = orirl::inference::infer(
        &settings,
        &input.catalogue,
        &input.tasks,
        &observations,
        &mut |p| {
            println!(
                "  final fit: iteration {} of {} at {:.2?}",
                p.iteration,
                p.max_iterations,
                t.elapsed()
            )
        },
    )?;
    println!(
        "final fit alone: {:.2?} ({:?})",
        t.elapsed(),
        result.solver_status
    );
    // The job before this one saw every session but the newest; this one reuses its points.
    let mut before = input.clone();
    before.sessions.pop();
    let starts = server::db::drift::session_starts(&mut conn, patient).await?;
    let untried = server::inference::teaching::untried_tasks(&mut conn, patient, &input).await?;
    let t = Instant::now();
    let mut first = engine::run(&before, None, None, &job, &mut |_, _| {})?;
    server::inference::after_fit(&before, &job, &starts, &untried, None, &mut first)?;
    println!(
        "whole job, nothing to reuse ({} sessions): {:.2?}: {:?}",
        before.sessions.len(),
        t.elapsed(),
        first.phases
    );
    let row = server::db::models::ModelRow {
        patient_id: patient,
        summary: server::db::models::ModelSummaryRow {
            version: 1,
            job_id: server::domain::JobId::new(),
            estimator: first.estimator.clone(),
            solver_status: first.solver_status.clone(),
            sessions_used: first.session_ids.len() as i64,
            shadow: server::db::Json(first.shadow.clone()),
            accepted: first.accepted,
            created_at: server::domain::Timestamp::now(),
        },
        session_ids: server::db::Json(first.session_ids.clone()),
        result: server::db::Json(first.result.clone()),
        prediction: server::db::Json(first.prediction.clone()),
        shadow_candidate: first.shadow_candidate.clone().map(server::db::Json),
        posterior_mode: first.posterior_mode.clone().map(server::db::Json),
    };
    for _ in 0..std::env::var("REPEAT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
    {
        let mut o = engine::run(&input, Some(&row), Some(&row), &job, &mut |_, _| {})?;
        server::inference::after_fit(&input, &job, &starts, &untried, Some(&row), &mut o)?;
    }
    let t = Instant::now();
    let mut out = engine::run(&input, Some(&row), Some(&row), &job, &mut |_, _| {})?;
    if let Some(c) = &out.history_fit {
        println!(
            "  its shadow candidate: {} rounds (training NLL {}), {:?}",
            c.iterations.len(),
            nlls(c),
            c.timings
        );
    }
    server::inference::after_fit(&input, &job, &starts, &untried, Some(&row), &mut out)?;
    println!(
        "whole job, one session later (from the previous version): {:.2?}: {:?}",
        t.elapsed(),
        out.phases
    );
    println!(
        "  its final fit: {} rounds (training NLL {}), {:?}",
        out.result.iterations.len(),
        nlls(&out.result),
        out.result.timings
    );
    split(
        &input,
        &settings,
        &out.result,
        row.posterior_mode.as_ref().map(|m| &m.0),
    );
    Ok(())
}

/// The uncertainty phase split: the Laplace posterior, then the next-session figures.
fn split(
    input: &engine::EngineInput,
    settings: &orirl::inference::Settings,
    r: &orirl::inference::InferenceResult,
    start: Option<&orirl::laplace::PosteriorMode>,
) {
    let obs: Vec<_> = input.sessions.iter().map(|(_, o)| o.clone()).collect();
    let (cat, tasks) = (&input.catalogue, &input.tasks);
    let t = Instant::now();
    let cold = orirl::laplace::Posterior::of_result(settings, cat, tasks, &obs, r).unwrap();
    let a = t.elapsed();
    let t = Instant::now();
    let p = orirl::laplace::Posterior::of_result_from(settings, cat, tasks, &obs, r, start, None)
        .unwrap();
    println!(
        "  laplace from the model: {a:.2?}, {} Hessians + {} gradients; from the previous mode: {:.2?}, {} + {}",
        cold.newton_hessians(),
        cold.newton_gradients(),
        t.elapsed(),
        p.newton_hessians(),
        p.newton_gradients()
    );
    let t = Instant::now();
    let _ = p.uncertainty(orirl::laplace::method(r.estimator)).unwrap();
    let b = t.elapsed();
    let t = Instant::now();
    let _ = orirl::informative::next_session(settings, &input.catalogue, &p).unwrap();
    println!("  uncertainty {b:.2?}, next_session {:.2?}", t.elapsed());
}

/// Each round's training NLL (nats), the kept one marked.
fn nlls(r: &orirl::inference::InferenceResult) -> String {
    let best = r
        .iterations
        .iter()
        .map(|i| i.nll.total.sum)
        .fold(f64::INFINITY, f64::min);
    r.iterations
        .iter()
        .map(|i| {
            let v = i.nll.total.sum;
            format!("{v:.2}{}", if v == best { "*" } else { "" })
        })
        .collect::<Vec<_>>()
        .join(" ")
}
