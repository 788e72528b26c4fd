//! Times one patient's inference job on a copy of a real database, phase by phase: the final
//! fit alone, then the whole job (shadow check, prediction experiment, final fit, uncertainty
//! and next-session figures, drift check) without and with the previous version to start from.
//! `bench-jobs` keeps its database when `BENCH_JOBS_KEEP` names a file to copy it to.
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
    let t = Instant::now();
    let first = engine::run(&before, None, None, &job, &mut |_, _| {})?;
    println!(
        "whole job, nothing to reuse ({} sessions): {:.2?}",
        before.sessions.len(),
        t.elapsed()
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
    };
    let starts = server::db::drift::session_starts(&mut conn, patient).await?;
    let untried = server::inference::teaching::untried_tasks(&mut conn, patient, &input).await?;
    let t = Instant::now();
    let mut out = engine::run(&input, Some(&row), Some(&row), &job, &mut |_, _| {})?;
    server::inference::after_fit(&input, &job, &starts, &untried, &mut out)?;
    println!(
        "whole job, one session later (from the previous version): {:.2?}: {:?}",
        t.elapsed(),
        out.phases
    );
    Ok(())
}
