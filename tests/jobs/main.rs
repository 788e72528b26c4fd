//! `bench-jobs`: inference-job throughput of the release server (`scripts/bench-jobs.sh N`).
//!
//! Over a fresh database it lets `--demo` seed staff (and drains the demo patients' jobs, so
//! they do not count), then, with the server restarted with `--workers 0` (jobs are only
//! queued), registers N patients, each with a goal in every one of the six built-in advice sets
//! and a robot, and uploads 40 sessions each of a simulated `short_activities` patient over the
//! six goals in turn (~520 choices: a month of twice-daily sessions). Then:
//!
//! 1. *first jobs*: the server restarted with its workers (default: one per core); the time from
//!    its start to every patient's job succeeded;
//! 2. *nightly*: one more session each uploaded under `--workers 0`, the server restarted with
//!    its workers; the time to drain again (each job has a current model 40 sessions old).
//!
//! It prints patients per minute for both and the server's peak RSS (VmHWM) in each phase,
//! sampling VmRSS every 100 ms as well. `BENCH_JOBS_KEEP=FILE` keeps a copy of the database
//! (for `server/examples/profile_job.rs`, which times one job phase by phase; SQLite only).
//!
//! Issue 15: `BENCH_JOBS_DB=postgres` runs it on a database of a PostgreSQL cluster it starts
//! itself (the tests' `robota_e2e::testdb`), and `BENCH_JOBS_WORKER_PROCESSES=K` drains with K
//! `server worker --workers 1` processes beside an API-only server instead of one server
//! with its workers (the peak RSS is then the largest of the worker processes').
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use orirl::catalogue::Catalogue;
use orirl::features::Group;
use orirl::simulator::{SimulatedPatient, Traits};
use orirl::task::Task;
use reqwest::Client;
use robota_e2e::{ServerCommand, ServerProcess, start_worker_of};
use serde_json::{Value, json};
use server::db::Location;
use sqlx::AnyPool;
use std::process::Stdio;

/// Sessions of the first jobs, per patient.
const SESSIONS: usize = 40;

/// The six built-in advice sets and the groups they target (migration 0002).
const ADVICE_SETS: [(&str, &[&str]); 6] = [
    ("forward_head_posture", &["neck"]),
    ("kyphotic_posture", &["pecs", "traps"]),
    ("wrist_tension", &["wrists"]),
    ("pelvic_tilt", &["back"]),
    ("hip_knee_flexion", &["hips", "hamstrings"]),
    ("limited_hallux_dorsiflexion", &["toes"]),
];

struct Patient {
    robot_token: String,
    /// SESSIONS + 1 logs, oldest first.
    logs: Vec<Value>,
}

/// `n` simulated sessions over the six goals in turn, twice a day, ending an hour ago.
fn logs(goals: &[String], n: usize, seed: u64) -> anyhow::Result<Vec<Value>> {
    let traits = Traits::preset("short_activities")?;
    let mut sim = SimulatedPatient::new(traits, Catalogue::prehab_rsi(), seed)?;
    let start = time::OffsetDateTime::now_utc()
        - time::Duration::hours(1)
        - time::Duration::hours(12 * n as i64);
    (0..n)
        .map(|i| {
            let (set, groups) = ADVICE_SETS[i % 6];
            let groups = groups
                .iter()
                .map(|g| Group::parse(g))
                .collect::<Result<Vec<_>, _>>()?;
            let task = Task::new(set, groups, 600.0);
            let at = start + time::Duration::hours(12 * i as i64);
            let log = protocol::engine::session_log(
                &sim.run_session(&task),
                goals[i % 6].parse()?,
                1,
                0,
                at,
            );
            Ok(serde_json::to_value(log)?)
        })
        .collect()
}

async fn post(http: &Client, url: String, token: &str, body: &Value) -> anyhow::Result<Value> {
    let r = http.post(&url).bearer_auth(token).json(body).send().await?;
    let status = r.status();
    let v: Value = r.json().await.unwrap_or(Value::Null);
    anyhow::ensure!(status.is_success(), "POST {url}: {status} {v}");
    Ok(v)
}

/// (VmRSS, VmHWM) of a process, kB.
fn memory(pid: u32) -> Option<(u64, u64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |name: &str| -> Option<u64> {
        status
            .lines()
            .find(|l| l.starts_with(name))?
            .split_whitespace()
            .nth(1)?
            .parse()
            .ok()
    };
    Some((field("VmRSS:")?, field("VmHWM:")?))
}

/// Inference jobs that are queued or running.
async fn open_jobs(pool: &AnyPool) -> anyhow::Result<i64> {
    Ok(sqlx::query_scalar(
        "SELECT COUNT(*) FROM inference_jobs WHERE state IN ('queued', 'running')",
    )
    .fetch_one(pool)
    .await?)
}

/// Starts the workers (the server with its own, or `worker_processes` worker processes beside
/// an API-only server), waits until no job is open; returns the seconds from the start and the
/// peak RSS (MB, the larger of VmHWM and the sampled VmRSS, of the largest process).
async fn drain(
    bin: &Path,
    db: &Location,
    pool: &AnyPool,
    worker_processes: usize,
) -> anyhow::Result<(f64, f64)> {
    let t0 = Instant::now();
    let mut workers = Vec::new();
    let server = if worker_processes == 0 {
        ServerCommand::new(bin, db).try_start().await?
    } else {
        for _ in 0..worker_processes {
            let args = ["--workers", "1"];
            workers.push(start_worker_of(bin, db, &args, "warn", Stdio::inherit()).await);
        }
        queued_only(bin, db).await?
    };
    let pids: Vec<u32> = if workers.is_empty() {
        vec![server.pid().context("server pid")?]
    } else {
        workers.iter().filter_map(|w| w.id()).collect()
    };
    let mut peak = 0;
    let sample = |peak: &mut u64| {
        for pid in &pids {
            if let Some((rss, hwm)) = memory(*pid) {
                *peak = (*peak).max(rss).max(hwm);
            }
        }
    };
    loop {
        sample(&mut peak);
        if open_jobs(pool).await? == 0 {
            break;
        }
        anyhow::ensure!(t0.elapsed() < Duration::from_secs(3600), "jobs not drained");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let secs = t0.elapsed().as_secs_f64();
    sample(&mut peak);
    server.stop_within(Duration::from_secs(20)).await;
    drop(workers);
    let failed: i64 =
        sqlx::query_scalar("SELECT COUNT(*) FROM inference_jobs WHERE state = 'failed'")
            .fetch_one(pool)
            .await?;
    anyhow::ensure!(failed == 0, "{failed} inference jobs failed");
    Ok((secs, peak as f64 / 1024.0))
}

/// Uploads logs `range` of every patient, 8 patients at a time.
async fn upload(
    http: &Client,
    base: &str,
    patients: &[Patient],
    range: std::ops::Range<usize>,
) -> anyhow::Result<()> {
    for chunk in patients.chunks(8) {
        let mut pending = Vec::new();
        for p in chunk {
            let (http, base, token) = (http.clone(), base.to_string(), p.robot_token.clone());
            let logs = p.logs[range.clone()].to_vec();
            pending.push(tokio::spawn(async move {
                for log in logs {
                    post(&http, format!("{base}/api/v1/robot/sessions"), &token, &log).await?;
                }
                anyhow::Ok(())
            }));
        }
        for h in pending {
            h.await??;
        }
    }
    Ok(())
}

async fn queued_only(bin: &Path, db: &Location) -> anyhow::Result<ServerProcess> {
    ServerCommand::new(bin, db)
        .args(["--workers", "0"])
        .try_start()
        .await
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().as_deref().unwrap_or("24").parse()?;
    anyhow::ensure!((1..=1000).contains(&n), "N must be 1 … 1000");
    let bin: PathBuf = args.next().map_or_else(
        || std::env::current_exe().map(|e| e.with_file_name("server")),
        |b| Ok(b.into()),
    )?;
    anyhow::ensure!(bin.exists(), "no server binary at {}", bin.display());
    // Absolute: the demo server runs in the scratch directory (where it writes its credentials).
    let bin = std::fs::canonicalize(&bin)?;
    let worker_processes: usize = std::env::var("BENCH_JOBS_WORKER_PROCESSES")
        .map_or(Ok(0), |k| k.parse())
        .context("BENCH_JOBS_WORKER_PROCESSES")?;
    let dir = tempfile::tempdir()?;
    let db = match std::env::var("BENCH_JOBS_DB").as_deref() {
        Ok("postgres") => robota_e2e::testdb::cluster().create_database().await,
        Ok("sqlite") | Err(_) => Location::Sqlite(dir.path().join("robota.db")),
        Ok(other) => anyhow::bail!("BENCH_JOBS_DB is sqlite or postgres, not {other}"),
    };

    // Staff from the demo seed; the demo patients' jobs drain first and do not count. (The demo
    // on PostgreSQL writes data/demo-credentials.json under the working directory.)
    let server = ServerCommand::new(&bin, &db)
        .arg("--demo")
        .current_dir(dir.path())
        .timeout(Duration::from_secs(600))
        .try_start()
        .await?;
    let pool = server::db::connect(db.clone()).await?;
    let creds: Value = serde_json::from_slice(&std::fs::read(
        dir.path().join(server::demo::credentials_path(&db)),
    )?)?;
    while open_jobs(&pool).await? > 0 {
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    server.stop_within(Duration::from_secs(20)).await;
    let staff = |role: &str| -> anyhow::Result<String> {
        Ok(creds["staff"]
            .as_array()
            .context("staff")?
            .iter()
            .find(|s| s["role"] == role)
            .context("role")?["api_token"]
            .as_str()
            .context("token")?
            .to_string())
    };
    let (admin, therapist) = (staff("admin")?, staff("therapist")?);
    let http = Client::builder().timeout(Duration::from_secs(60)).build()?;

    // Patients, goals, robots and 40 sessions each, only queued.
    let server = queued_only(&bin, &db).await?;
    let base = server.base.clone();
    let mut patients = Vec::with_capacity(n);
    for i in 0..n {
        let p = post(
            &http,
            format!("{base}/api/v1/patients"),
            &therapist,
            &json!({ "display_name": format!("Bench patient {i}") }),
        )
        .await?;
        let pid = p["id"].as_str().context("patient id")?.to_string();
        let mut goals = Vec::new();
        for (set, _) in ADVICE_SETS {
            let g = post(
                &http,
                format!("{base}/api/v1/patients/{pid}/goals"),
                &therapist,
                &json!({ "advice_set": set }),
            )
            .await?;
            goals.push(g["id"].as_str().context("goal id")?.to_string());
        }
        let r = post(
            &http,
            format!("{base}/api/v1/patients/{pid}/robots"),
            &admin,
            &json!({ "name": format!("bench-{i}") }),
        )
        .await?;
        patients.push(Patient {
            robot_token: r["token"].as_str().context("robot token")?.to_string(),
            logs: logs(&goals, SESSIONS + 1, 100 + i as u64)?,
        });
    }
    let t = Instant::now();
    upload(&http, &base, &patients, 0..SESSIONS).await?;
    eprintln!(
        "seeded {n} patients × {SESSIONS} sessions in {:.1} s",
        t.elapsed().as_secs_f64()
    );
    server.stop_within(Duration::from_secs(20)).await;
    let (first_s, first_mb) = drain(&bin, &db, &pool, worker_processes).await?;

    let server = queued_only(&bin, &db).await?;
    upload(&http, &server.base, &patients, SESSIONS..SESSIONS + 1).await?;
    server.stop_within(Duration::from_secs(20)).await;
    let (night_s, night_mb) = drain(&bin, &db, &pool, worker_processes).await?;

    // Per model version of the bench patients: choices learned from, the final fit's time (read
    // from the stored result here: SQLite's json_extract is not PostgreSQL's).
    let stored: Vec<(i64, String)> = sqlx::query_as(
        "SELECT m.version, m.result_json FROM model_versions m \
         WHERE m.patient_id IN (SELECT patient_id FROM robots WHERE name LIKE 'bench-%')",
    )
    .fetch_all(&pool)
    .await?;
    let rows: Vec<(i64, f64, f64)> = stored
        .iter()
        .map(|(version, json)| {
            let r: Value = serde_json::from_str(json)?;
            let number = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
            anyhow::Ok((
                *version,
                number(&r["choices"]),
                number(&r["timings"]["total_ms"]),
            ))
        })
        .collect::<anyhow::Result<_>>()?;
    let mean = |version: i64, f: fn(&(i64, f64, f64)) -> f64| {
        let v: Vec<f64> = rows.iter().filter(|r| r.0 == version).map(f).collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    println!(
        "bench-jobs: {n} patients, {SESSIONS} sessions over 6 advice sets each ({:.0} choices a patient); {} model versions stored; {}, {}",
        mean(1, |r| r.1),
        rows.len(),
        match db {
            Location::Sqlite(_) => "SQLite",
            Location::Postgres(_) => "PostgreSQL",
        },
        if worker_processes == 0 {
            "one server with its workers".to_string()
        } else {
            format!("{worker_processes} worker processes of one worker each")
        }
    );
    println!(
        "final fit (engine timings, mean): first job {:.0} ms, nightly job {:.0} ms",
        mean(1, |r| r.2),
        mean(2, |r| r.2)
    );
    println!(
        "first jobs:  {n} patients drained in {first_s:.1} s = {:.1} patients/min; server peak RSS {first_mb:.0} MB",
        n as f64 * 60.0 / first_s
    );
    println!(
        "nightly (+1 session each): drained in {night_s:.1} s = {:.1} patients/min; server peak RSS {night_mb:.0} MB",
        n as f64 * 60.0 / night_s
    );
    // For `server/examples/profile_job.rs`: the database, every job done, kept on request.
    if let (Ok(keep), Location::Sqlite(_)) = (std::env::var("BENCH_JOBS_KEEP"), &db) {
        sqlx::query("VACUUM INTO ?")
            .bind(&keep)
            .execute(&pool)
            .await?;
        eprintln!("database kept in {keep}");
    }
    Ok(())
}
