//! `load`: N simulated robots against the release server on 127.0.0.1, for a bounded time.
//!
//! It starts `server --demo` over a fresh database, registers N patients, each with a goal and
//! a robot (through the staff API, as a clinic would), then runs N robot loops: poll
//! `GET /api/v1/robot/plan` with `If-None-Match` every `--poll-secs` (jittered), and upload a
//! session every `--upload-every` polls. It samples the server's RSS and CPU from /proc, then
//! prints (and writes as JSON to `--out`) errors, p50/p99/max latency per request kind and the
//! sessions per second sustained, and checks that every accepted upload is stored.
//!
//! `--db postgres` runs it on a PostgreSQL database of a cluster it starts itself (the tests'
//! `robota_e2e::testdb`: fsync off, so it measures the servers rather than the disk), and
//! `--replicas N` starts N servers over the one database (the first seeds the demo; every one
//! runs the same `--workers`), the robots spread over them in turn; CPU and RSS are then summed
//! over the replicas, and on PostgreSQL the cluster's own CPU is printed beside them.
//!
//! ```sh
//! scripts/load.sh                       # 2,000 robots for 10 minutes
//! scripts/load.sh --robots 200 --secs 20
//! scripts/load.sh --robots 200 --secs 20 --db postgres --replicas 2
//! ```
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use reqwest::{Client, StatusCode};
use robota_e2e::ServerCommand;
use serde_json::{Value, json};
use server::db::Location;

struct Options {
    robots: usize,
    secs: u64,
    poll_secs: f64,
    upload_every: u64,
    workers: Option<String>,
    server_bin: PathBuf,
    out: Option<PathBuf>,
    postgres: bool,
    replicas: usize,
}

fn options() -> anyhow::Result<Options> {
    let mut o = Options {
        robots: 2000,
        secs: 600,
        poll_secs: 10.0,
        upload_every: 6,
        workers: None,
        server_bin: std::env::current_exe()?.with_file_name("server"),
        out: None,
        postgres: false,
        replicas: 1,
    };
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        let mut value = || it.next().with_context(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--robots" => o.robots = value()?.parse()?,
            "--secs" => o.secs = value()?.parse()?,
            "--poll-secs" => o.poll_secs = value()?.parse()?,
            "--upload-every" => o.upload_every = value()?.parse()?,
            "--workers" => o.workers = Some(value()?.clone()),
            "--server-bin" => o.server_bin = value()?.into(),
            "--out" => o.out = Some(value()?.into()),
            "--db" => {
                o.postgres = match value()?.as_str() {
                    "sqlite" => false,
                    "postgres" => true,
                    other => bail!("--db is sqlite or postgres, not {other}"),
                }
            }
            "--replicas" => o.replicas = value()?.parse()?,
            other => bail!("unknown flag {other}"),
        }
    }
    // Bounded: at most an hour, at most 10,000 robots.
    anyhow::ensure!(
        o.secs <= 3600
            && o.robots <= 10_000
            && o.upload_every >= 1
            && o.poll_secs > 0.0
            && (1..=8).contains(&o.replicas)
    );
    Ok(o)
}

/// Latencies (µs) and outcomes of one request kind.
#[derive(Default)]
struct Kind {
    micros: Vec<u64>,
    errors: u64,
    statuses: BTreeMap<u16, u64>,
}

type Stats = Arc<Mutex<BTreeMap<&'static str, Kind>>>;

fn record(stats: &Stats, kind: &'static str, took: Duration, status: Option<StatusCode>, ok: bool) {
    let mut s = stats.lock().unwrap();
    let k = s.entry(kind).or_default();
    k.micros.push(took.as_micros() as u64);
    if let Some(st) = status {
        *k.statuses.entry(st.as_u16()).or_default() += 1;
    }
    if !ok {
        k.errors += 1;
    }
}

struct RobotSetup {
    token: String,
    goal_id: String,
}

/// RSS (kB) and CPU ticks (user + system) of a process.
fn proc_sample(pid: u32) -> Option<(u64, u64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let rss = status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let after = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    Some((rss, ticks))
}

/// RSS (kB, summed) and CPU ticks (summed) of several processes.
fn procs_sample(pids: &[u32]) -> Option<(u64, u64)> {
    pids.iter().try_fold((0, 0), |(rss, ticks), pid| {
        let (r, t) = proc_sample(*pid)?;
        Some((rss + r, ticks + t))
    })
}

/// CPU ticks of every `postgres` process on the machine (the benchmark's own cluster: nothing
/// else runs PostgreSQL here while it runs).
fn postgres_ticks() -> u64 {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return 0;
    };
    dir.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            std::fs::read_to_string(format!("/proc/{pid}/comm"))
                .is_ok_and(|c| c.trim() == "postgres")
        })
        .filter_map(|pid| proc_sample(pid).map(|(_, t)| t))
        .sum()
}

async fn post(http: &Client, url: String, token: &str, body: &Value) -> anyhow::Result<Value> {
    let r = http.post(&url).bearer_auth(token).json(body).send().await?;
    let status = r.status();
    let v: Value = r.json().await.unwrap_or(Value::Null);
    anyhow::ensure!(status.is_success(), "POST {url}: {status} {v}");
    Ok(v)
}

fn session(goal_id: &str, plan_version: i64) -> Value {
    let end = time::OffsetDateTime::now_utc() - time::Duration::seconds(5);
    let start = end - time::Duration::seconds(600);
    let at = |s: i64| {
        (start + time::Duration::seconds(s))
            .format(&time::format_description::well_known::Rfc3339)
            .unwrap()
    };
    json!({
        "session_id": uuid::Uuid::new_v4(),
        "goal_id": goal_id,
        "goal_version": 1,
        "plan_version": plan_version,
        "started_at": at(0),
        "ended_at": at(600),
        "end_reason": "time_budget",
        "activities": [
            { "option": "back.standing", "started_at": at(30), "duration_s": 95.0 },
            { "option": "neck.non_standing", "started_at": at(150), "duration_s": 150.0 },
            { "option": "back.non_standing", "started_at": at(330), "duration_s": 200.0 }
        ],
        "events": [ { "kind": "break_prompt", "at": at(305) } ]
    })
}

async fn robot_loop(
    http: Client,
    base: String,
    r: RobotSetup,
    o: Arc<Options>,
    deadline: Instant,
    stats: Stats,
    seed: u64,
) {
    let mut etag: Option<String> = None;
    let mut plan_version = 0i64;
    // Spread the robots over the first poll interval, then jitter each wait by ±20 %.
    let mut rng = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng % 10_000) as f64 / 10_000.0
    };
    tokio::time::sleep(Duration::from_secs_f64(o.poll_secs * next())).await;
    let mut polls = 0u64;
    while Instant::now() < deadline {
        let mut req = http
            .get(format!("{base}/api/v1/robot/plan"))
            .bearer_auth(&r.token);
        if let Some(t) = &etag {
            req = req.header("if-none-match", t);
        }
        let t0 = Instant::now();
        match req.send().await {
            Ok(resp) => {
                let status = resp.status();
                let kind = if status == StatusCode::NOT_MODIFIED {
                    "plan 304"
                } else {
                    "plan 200"
                };
                if status == StatusCode::OK {
                    etag = resp
                        .headers()
                        .get("etag")
                        .and_then(|v| v.to_str().ok())
                        .map(str::to_string);
                    match resp.json::<Value>().await {
                        Ok(v) => plan_version = v["plan_version"].as_i64().unwrap_or(plan_version),
                        Err(_) => {
                            record(&stats, kind, t0.elapsed(), Some(status), false);
                            continue;
                        }
                    }
                }
                let ok = status == StatusCode::OK || status == StatusCode::NOT_MODIFIED;
                record(&stats, kind, t0.elapsed(), Some(status), ok);
            }
            Err(_) => record(&stats, "plan (no answer)", t0.elapsed(), None, false),
        }
        polls += 1;
        if polls.is_multiple_of(o.upload_every) && Instant::now() < deadline {
            let body = session(&r.goal_id, plan_version);
            let t0 = Instant::now();
            match http
                .post(format!("{base}/api/v1/robot/sessions"))
                .bearer_auth(&r.token)
                .json(&body)
                .send()
                .await
            {
                Ok(resp) => {
                    let status = resp.status();
                    let _ = resp.bytes().await;
                    record(
                        &stats,
                        "upload",
                        t0.elapsed(),
                        Some(status),
                        status == StatusCode::CREATED,
                    );
                }
                Err(_) => record(&stats, "upload", t0.elapsed(), None, false),
            }
        }
        let wait = o.poll_secs * (0.8 + 0.4 * next());
        tokio::time::sleep(Duration::from_secs_f64(wait)).await;
    }
}

fn pct(sorted: &[u64], p: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i] as f64 / 1000.0
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let o = Arc::new(options()?);
    anyhow::ensure!(
        o.server_bin.exists(),
        "no server binary at {} (build it with --release)",
        o.server_bin.display()
    );
    // Absolute: the servers run in the scratch directory (where the demo writes its credentials).
    let server_bin = std::fs::canonicalize(&o.server_bin)?;
    let dir = tempfile::tempdir()?;
    let db = if o.postgres {
        robota_e2e::testdb::cluster().create_database().await
    } else {
        Location::Sqlite(dir.path().join("robota.db"))
    };
    let mut servers = Vec::new();
    for i in 0..o.replicas {
        // The demo on PostgreSQL writes data/demo-credentials.json under the working directory.
        let mut cmd = ServerCommand::new(&server_bin, &db)
            .current_dir(dir.path())
            .timeout(Duration::from_secs(600));
        if i == 0 {
            cmd = cmd.arg("--demo");
        }
        // The servers log at WARN unless `LOAD_SERVER_LOG` sets their filter.
        if let Ok(filter) = std::env::var("LOAD_SERVER_LOG") {
            cmd = cmd.env("ROBOTA_LOG", filter);
        }
        if let Some(w) = &o.workers {
            cmd = cmd.args(["--workers", w]);
        }
        servers.push(cmd.try_start().await?);
    }
    let pids: Vec<u32> = servers
        .iter()
        .map(|s| s.pid().context("server pid"))
        .collect::<anyhow::Result<_>>()?;
    let bases: Vec<String> = servers.iter().map(|s| s.base.clone()).collect();
    let base = bases[0].clone();
    let creds: Value = serde_json::from_slice(&std::fs::read(
        dir.path().join(server::demo::credentials_path(&db)),
    )?)?;
    let staff = |role: &str| -> String {
        creds["staff"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["role"] == role)
            .unwrap()["api_token"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let (admin, therapist) = (staff("admin"), staff("therapist"));
    let http = Client::builder()
        .timeout(Duration::from_secs(30))
        .pool_max_idle_per_host(512)
        .build()?;

    // Seed: N patients with a goal and a robot each, 8 at a time.
    let seed_start = Instant::now();
    let mut robots = Vec::with_capacity(o.robots);
    let mut pending = Vec::new();
    for i in 0..o.robots {
        let (http, base, admin, therapist) =
            (http.clone(), base.clone(), admin.clone(), therapist.clone());
        pending.push(tokio::spawn(async move {
            let p = post(
                &http,
                format!("{base}/api/v1/patients"),
                &therapist,
                &json!({ "display_name": format!("Load patient {i}") }),
            )
            .await?;
            let pid = p["id"].as_str().context("patient id")?.to_string();
            let g = post(
                &http,
                format!("{base}/api/v1/patients/{pid}/goals"),
                &therapist,
                &json!({ "advice_set": "pelvic_tilt" }),
            )
            .await?;
            let r = post(
                &http,
                format!("{base}/api/v1/patients/{pid}/robots"),
                &admin,
                &json!({ "name": format!("load-{i}") }),
            )
            .await?;
            anyhow::Ok(RobotSetup {
                token: r["token"].as_str().context("robot token")?.to_string(),
                goal_id: g["id"].as_str().context("goal id")?.to_string(),
            })
        }));
        if pending.len() == 8 {
            for h in pending.drain(..) {
                robots.push(h.await??);
            }
        }
    }
    for h in pending.drain(..) {
        robots.push(h.await??);
    }
    eprintln!(
        "seeded {} patients, goals and robots in {:.1} s",
        robots.len(),
        seed_start.elapsed().as_secs_f64()
    );

    // Run.
    let stats: Stats = Arc::default();
    let start = Instant::now();
    let deadline = start + Duration::from_secs(o.secs);
    let (rss0, ticks0) = procs_sample(&pids).context("reading /proc")?;
    let pg_ticks0 = postgres_ticks();
    let sampler = {
        let stop = deadline;
        let pids = pids.clone();
        tokio::spawn(async move {
            let mut rss_max = rss0;
            let mut rss_sum = 0u64;
            let mut n = 0u64;
            while Instant::now() < stop {
                tokio::time::sleep(Duration::from_secs(1)).await;
                if let Some((rss, _)) = procs_sample(&pids) {
                    rss_max = rss_max.max(rss);
                    rss_sum += rss;
                    n += 1;
                }
            }
            (rss_max, rss_sum / n.max(1))
        })
    };
    let tasks: Vec<_> = robots
        .into_iter()
        .enumerate()
        .map(|(i, r)| {
            tokio::spawn(robot_loop(
                http.clone(),
                bases[i % bases.len()].clone(),
                r,
                o.clone(),
                deadline,
                stats.clone(),
                i as u64 + 1,
            ))
        })
        .collect();
    for t in tasks {
        t.await?;
    }
    let wall = start.elapsed().as_secs_f64();
    let (_, ticks1) = procs_sample(&pids).context("reading /proc")?;
    let pg_cpu_s = postgres_ticks().saturating_sub(pg_ticks0) as f64 / 100.0;
    let (rss_max, rss_avg) = sampler.await?;
    let cpu_s = (ticks1 - ticks0) as f64 / 100.0; // USER_HZ is 100 on Linux
    for server in servers {
        server.stop_within(Duration::from_secs(20)).await;
    }

    // Every accepted upload is stored (demo history excluded by goal).
    let pool = server::db::connect(db.clone()).await?;
    let stored: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM session_logs s JOIN robots r ON r.id = s.robot_id WHERE r.name LIKE 'load-%'",
    )
    .fetch_one(&pool)
    .await?;
    let stats = stats.lock().unwrap();
    let uploads_ok = stats
        .get("upload")
        .map_or(0, |k| *k.statuses.get(&201).unwrap_or(&0));
    let total: usize = stats.values().map(|k| k.micros.len()).sum();
    let errors: u64 = stats.values().map(|k| k.errors).sum();
    println!(
        "load: {} robots for {:.0} s against {} replica(s) on {} ({}; poll every {} s, upload every {} polls)",
        o.robots,
        wall,
        o.replicas,
        if o.postgres { "PostgreSQL" } else { "SQLite" },
        bases.join(", "),
        o.poll_secs,
        o.upload_every
    );
    println!(
        "{:<18} {:>9} {:>7} {:>9} {:>9} {:>9}  statuses",
        "kind", "requests", "errors", "p50 ms", "p99 ms", "max ms"
    );
    let mut kinds = serde_json::Map::new();
    for (name, k) in stats.iter() {
        let mut m = k.micros.clone();
        m.sort_unstable();
        let (p50, p99, max) = (pct(&m, 0.5), pct(&m, 0.99), pct(&m, 1.0));
        println!(
            "{name:<18} {:>9} {:>7} {p50:>9.2} {p99:>9.2} {max:>9.2}  {:?}",
            m.len(),
            k.errors,
            k.statuses
        );
        kinds.insert(name.to_string(), json!({ "requests": m.len(), "errors": k.errors, "p50_ms": p50, "p99_ms": p99, "max_ms": max, "statuses": k.statuses }));
    }
    let sessions_per_s = uploads_ok as f64 / wall;
    println!(
        "total {total} requests ({:.0}/s), {errors} errors; {uploads_ok} sessions accepted ({sessions_per_s:.1}/s), {stored} stored; \
         server RSS {:.0} MB at start, {:.0} MB mean, {:.0} MB max; server CPU {cpu_s:.0} s = {:.0} % of one core{}",
        total as f64 / wall,
        rss0 as f64 / 1024.0,
        rss_avg as f64 / 1024.0,
        rss_max as f64 / 1024.0,
        100.0 * cpu_s / wall,
        if o.postgres {
            format!(
                "; PostgreSQL CPU {pg_cpu_s:.0} s = {:.0} %",
                100.0 * pg_cpu_s / wall
            )
        } else {
            String::new()
        }
    );
    let summary = json!({
        "robots": o.robots, "seconds": wall, "poll_secs": o.poll_secs, "upload_every": o.upload_every,
        "requests": total, "errors": errors, "kinds": kinds,
        "sessions_accepted": uploads_ok, "sessions_stored": stored, "sessions_per_s": sessions_per_s,
        "rss_mb": { "start": rss0 / 1024, "mean": rss_avg / 1024, "max": rss_max / 1024 },
        "cpu_s": cpu_s, "cpu_percent_of_one_core": 100.0 * cpu_s / wall,
        "replicas": o.replicas, "backend": if o.postgres { "postgres" } else { "sqlite" },
        "postgres_cpu_s": pg_cpu_s,
    });
    if let Some(out) = &o.out {
        std::fs::write(out, serde_json::to_string_pretty(&summary)?)?;
    }
    anyhow::ensure!(
        stored as u64 == uploads_ok,
        "{uploads_ok} uploads accepted but {stored} stored"
    );
    Ok(())
}
