//! The real `server` and `robot-agent` binaries on 127.0.0.1 for the agent and fault suites: a
//! demo server on a chosen port (so it can be restarted on the same one) and agents driven
//! against it.
use std::collections::HashSet;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use serde_json::Value;
use tokio::process::Command;

use server::db::Location;

use crate::process::{ServerProcess, agent_binary};

/// A free loopback port (bound and released; the server binds it right after).
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A demo server process.
pub struct Server {
    process: Option<ServerProcess>,
    pub port: u16,
    pub creds: Value,
    http: reqwest::Client,
    /// Sessions the demo seed stored (its simulated history), left out of [`Server::session_ids`].
    seeded: HashSet<String>,
}

impl Server {
    /// Start a demo server with its database in `dir` on a free port.
    pub async fn start(dir: &Path) -> Server {
        Server::start_on(dir, free_port()).await
    }

    /// Start (or restart) the demo server over `dir`'s database ([`crate::testdb::db_for_dir`])
    /// on `port`.
    pub async fn start_on(dir: &Path, port: u16) -> Server {
        let db = crate::testdb::db_for_dir(dir).await;
        Server::start_over(dir, db, port).await
    }

    /// [`Server::start_on`] over `dir/robota.db` whatever `ROBOTA_TEST_DB` says (tests of
    /// SQLite's own file: crashes, integrity).
    pub async fn start_on_sqlite(dir: &Path, port: u16) -> Server {
        Server::start_over(dir, Location::Sqlite(dir.join("robota.db")), port).await
    }

    /// (Re)start a demo server over `db` on `port` with more flags (`--workers`,
    /// `--job-lease-s` …), logging at `info` (each finished job, each lease taken back) into
    /// `dir/<log>`: one of several replicas sharing `dir`'s database and demo credentials.
    pub async fn start_with(
        dir: &Path,
        db: Location,
        port: u16,
        args: &[&str],
        log: &str,
    ) -> Server {
        let filter = "info,sqlx=warn,tower_http=warn";
        Server::launch(dir, db, port, args, log, filter).await
    }

    async fn start_over(dir: &Path, db: Location, port: u16) -> Server {
        Server::launch(dir, db, port, &[], "server.log", "warn").await
    }

    async fn launch(
        dir: &Path,
        db: Location,
        port: u16,
        args: &[&str],
        log: &str,
        filter: &str,
    ) -> Server {
        let log_path = dir.join(log);
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .unwrap();
        let process = ServerProcess::command(&db)
            .current_dir(dir)
            .port(port)
            .arg("--demo")
            .args(args)
            .env("ROBOTA_LOG", filter)
            .stderr(log)
            .timeout(Duration::from_secs(30))
            .try_start()
            .await
            .unwrap_or_else(|e| {
                panic!(
                    "server did not come up ({e:#}): {}",
                    std::fs::read_to_string(&log_path).unwrap_or_default()
                )
            });
        let http = reqwest::Client::new();
        let creds: Value = serde_json::from_slice(
            // Beside the SQLite file; under the working directory for PostgreSQL.
            &std::fs::read(dir.join(server::demo::credentials_path(&db)))
                .expect("demo-credentials.json"),
        )
        .unwrap();
        let mut server = Server {
            process: Some(process),
            port,
            creds,
            http,
            seeded: HashSet::new(),
        };
        // Taken at the first start only, so a restart does not hide what arrived in between.
        let baseline = dir.join("seeded-sessions.json");
        server.seeded = match std::fs::read(&baseline) {
            Ok(b) => serde_json::from_slice(&b).unwrap(),
            Err(_) => {
                let mut all = HashSet::new();
                for p in server.creds["patients"].as_array().unwrap().clone() {
                    all.extend(
                        server
                            .all_session_ids(p["patient_id"].as_str().unwrap())
                            .await,
                    );
                }
                std::fs::write(&baseline, serde_json::to_vec(&all).unwrap()).unwrap();
                // The seed's inference jobs publish new plans when they finish; a test that
                // expects an unchanged plan (a 304) must not race them.
                server.wait_for_seeded_jobs().await;
                all
            }
        };
        server
    }

    /// Waits (at most 120 s) until no demo patient has a queued or running inference job.
    async fn wait_for_seeded_jobs(&self) {
        let deadline = std::time::Instant::now() + Duration::from_secs(120);
        for p in self.creds["patients"].as_array().unwrap() {
            let path = format!("/patients/{}/jobs", p["patient_id"].as_str().unwrap());
            loop {
                let jobs = self.get(&path).await;
                let open = jobs
                    .as_array()
                    .expect("a JSON list of jobs")
                    .iter()
                    .any(|j| j["state"] == "queued" || j["state"] == "running");
                if !open {
                    break;
                }
                assert!(
                    std::time::Instant::now() < deadline,
                    "demo jobs still open: {jobs}"
                );
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        }
    }

    /// Stop the server process (SIGKILL: the harshest way a server goes away).
    pub async fn stop(&mut self) {
        if let Some(p) = self.process.take() {
            p.kill().await;
        }
    }

    pub fn url(&self) -> String {
        format!("http://127.0.0.1:{}", self.port)
    }

    /// The `i`-th demo robot: (token, patient id).
    pub fn robot(&self, i: usize) -> (String, String) {
        let r = &self.creds["robots"][i];
        (
            r["token"].as_str().unwrap().to_string(),
            r["patient_id"].as_str().unwrap().to_string(),
        )
    }

    /// A staff API token that may read every demo patient's sessions.
    pub fn therapist_token(&self) -> String {
        let staff = self.creds["staff"].as_array().unwrap();
        let t = staff
            .iter()
            .find(|s| s["role"] == "therapist")
            .expect("a demo therapist");
        t["api_token"].as_str().unwrap().to_string()
    }

    /// GET a staff API path as the therapist.
    pub async fn get(&self, path: &str) -> Value {
        let r = self
            .http
            .get(format!("{}/api/v1{path}", self.url()))
            .bearer_auth(self.therapist_token())
            .send()
            .await
            .unwrap();
        assert!(r.status().is_success(), "GET {path}: {}", r.status());
        r.json().await.unwrap()
    }

    /// PATCH a staff API path as the therapist.
    pub async fn patch(&self, path: &str, body: &Value) -> Value {
        let r = self
            .http
            .patch(format!("{}/api/v1{path}", self.url()))
            .bearer_auth(self.therapist_token())
            .json(body)
            .send()
            .await
            .unwrap();
        let status = r.status();
        let v: Value = r.json().await.unwrap_or(Value::Null);
        assert!(status.is_success(), "PATCH {path}: {status} {v}");
        v
    }

    /// POST a staff API path as the therapist; returns the status and the body.
    pub async fn post(&self, path: &str, body: &Value) -> (u16, Value) {
        let r = self
            .http
            .post(format!("{}/api/v1{path}", self.url()))
            .bearer_auth(self.therapist_token())
            .json(body)
            .send()
            .await
            .unwrap();
        let status = r.status().as_u16();
        (status, r.json().await.unwrap_or(Value::Null))
    }

    /// Every session id stored for `patient`.
    async fn all_session_ids(&self, patient: &str) -> Vec<String> {
        let list = self
            .get(&format!("/patients/{patient}/sessions?limit=1000"))
            .await;
        list.as_array()
            .expect("a JSON list of sessions")
            .iter()
            .map(|s| s["session_id"].as_str().expect("session_id").to_string())
            .collect()
    }

    /// Session ids stored for `patient` by the tests' robots (not the demo's seeded history).
    pub async fn session_ids(&self, patient: &str) -> Vec<String> {
        let mut ids: Vec<String> = self
            .all_session_ids(patient)
            .await
            .into_iter()
            .filter(|id| !self.seeded.contains(id))
            .collect();
        ids.sort();
        ids
    }

    /// The stored log of one session.
    pub async fn session(&self, patient: &str, id: &str) -> Value {
        self.get(&format!("/patients/{patient}/sessions/{id}"))
            .await["log"]
            .clone()
    }
}

/// An agent's data directory and token file.
pub struct Robot {
    pub data: PathBuf,
    pub token_file: PathBuf,
    pub patient: String,
    pub server_url: String,
}

impl Robot {
    /// Robot `i` of `server`, with its own data directory under `dir`.
    pub fn new(server: &Server, i: usize, dir: &Path) -> Robot {
        let (token, patient) = server.robot(i);
        let token_file = dir.join(format!("robot-{i}.token"));
        std::fs::write(&token_file, format!("{token}\n")).unwrap();
        Robot {
            data: dir.join(format!("robot-{i}-data")),
            token_file,
            patient,
            server_url: server.url(),
        }
    }

    /// A `robot-agent` command for this robot (fast polls and short backoff, as tests need).
    pub fn cmd(&self, args: &[&str]) -> Command {
        let mut c = Command::new(agent_binary());
        c.args(args)
            .env_remove("ROBOTA_TOKEN")
            .env_remove("ROBOTA_CONFIG")
            .env("ROBOTA_SERVER", &self.server_url)
            .env("ROBOTA_TOKEN_FILE", &self.token_file)
            .env("ROBOTA_DATA_DIR", &self.data)
            .env("ROBOTA_POLL_SECS", "1")
            .env("ROBOTA_MAX_BACKOFF_SECS", "1")
            .env("ROBOTA_TIMEOUT_SECS", "5")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .kill_on_drop(true);
        c
    }

    /// Run the agent to completion (at most `limit`); returns (exit code, stdout, stderr).
    pub async fn run(&self, args: &[&str], limit: Duration) -> (i32, String, String) {
        let child = self.cmd(args).spawn().expect("spawn agent");
        let out = tokio::time::timeout(limit, child.wait_with_output())
            .await
            .unwrap_or_else(|_| panic!("robot-agent {args:?} did not finish within {limit:?}"))
            .unwrap();
        (
            out.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }

    /// `robot-agent status --json`.
    pub async fn status(&self) -> Value {
        let (code, out, err) = self
            .run(&["status", "--json"], Duration::from_secs(30))
            .await;
        assert_eq!(code, 0, "status failed: {err}");
        serde_json::from_str(&out).unwrap()
    }

    /// Files in the outbox.
    pub fn queued(&self) -> usize {
        std::fs::read_dir(self.data.join("outbox"))
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                    .count()
            })
            .unwrap_or(0)
    }
}

/// Session ids the agent reported on stderr ("session 3/10 <uuid> done: …").
pub fn reported_sessions(stderr: &str) -> Vec<String> {
    stderr
        .lines()
        .filter_map(|l| l.strip_prefix("robot-agent: session "))
        .filter_map(|l| l.split_whitespace().nth(1))
        .map(str::to_string)
        .collect()
}

/// VmRSS of a process in kB.
pub fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}
