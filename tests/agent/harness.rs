//! Running the real `server` and `robot-agent` binaries on 127.0.0.1 for the agent's end-to-end
//! tests: build them once, start a demo server on a chosen port (so it can be restarted on the same
//! one), and drive agents against it.
use std::collections::HashSet;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::OnceLock;
use std::time::Duration;

use serde_json::Value;
use tokio::process::{Child, Command};

/// Paths of the two binaries, built with the same profile and target dir as this test.
pub struct Bins {
    pub server: PathBuf,
    pub agent: PathBuf,
}

/// Build `server` and `robot-agent` once per test run. Integration tests only get
/// `CARGO_BIN_EXE_*` for their own package, so the binaries are built here with the same cargo,
/// profile and target dir. `ROBOTA_E2E_SERVER_BIN` / `ROBOTA_E2E_AGENT_BIN` name prebuilt ones
/// instead (e.g. release builds for measurements).
pub fn bins() -> &'static Bins {
    static BINS: OnceLock<Result<Bins, String>> = OnceLock::new();
    let built = BINS.get_or_init(|| {
        // …/target/<profile>/deps/agent-<hash>
        let exe = std::env::current_exe().expect("test executable path");
        let profile_dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("target/<profile>")
            .to_path_buf();
        let given = |var: &str| std::env::var_os(var).map(PathBuf::from);
        if let (Some(server), Some(agent)) = (
            given("ROBOTA_E2E_SERVER_BIN"),
            given("ROBOTA_E2E_AGENT_BIN"),
        ) {
            return Ok(Bins { server, agent });
        }
        let target_dir = profile_dir.parent().expect("target dir").to_path_buf();
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = std::process::Command::new(cargo);
        cmd.args([
            "build",
            "--quiet",
            "-p",
            "server",
            "-p",
            "robot-agent",
            "--bins",
        ])
        .env("CARGO_TARGET_DIR", &target_dir)
        .current_dir(env!("CARGO_MANIFEST_DIR"));
        if profile_dir.file_name().is_some_and(|n| n == "release") {
            cmd.arg("--release");
        }
        match cmd.status() {
            Ok(s) if s.success() => Ok(Bins {
                server: given("ROBOTA_E2E_SERVER_BIN")
                    .unwrap_or_else(|| profile_dir.join("server")),
                agent: given("ROBOTA_E2E_AGENT_BIN")
                    .unwrap_or_else(|| profile_dir.join("robot-agent")),
            }),
            other => Err(format!(
                "building the server and agent binaries failed: {other:?}"
            )),
        }
    });
    // Fail every test at once instead of rebuilding per test.
    built.as_ref().unwrap_or_else(|e| panic!("{e}"))
}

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
    child: Option<Child>,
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

    /// Start (or restart) the demo server over `dir`'s database on `port`.
    pub async fn start_on(dir: &Path, port: u16) -> Server {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(dir.join("server.log"))
            .unwrap();
        let child = Command::new(&bins().server)
            .arg("--demo")
            .arg("--db")
            .arg(dir.join("robota.db"))
            .arg("--listen")
            .arg(format!("127.0.0.1:{port}"))
            .env("ROBOTA_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log)
            .kill_on_drop(true)
            .spawn()
            .expect("spawn server");
        let http = reqwest::Client::new();
        let health = format!("http://127.0.0.1:{port}/api/v1/health");
        let mut up = false;
        for _ in 0..600 {
            if let Ok(r) = http.get(&health).send().await
                && r.status().is_success()
            {
                up = true;
                break;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        assert!(
            up,
            "server did not come up: {}",
            std::fs::read_to_string(dir.join("server.log")).unwrap_or_default()
        );
        let creds: Value = serde_json::from_slice(
            &std::fs::read(dir.join("demo-credentials.json")).expect("demo-credentials.json"),
        )
        .unwrap();
        let mut server = Server {
            child: Some(child),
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
                all
            }
        };
        server
    }

    /// Stop the server process (SIGKILL: the harshest way a server goes away).
    pub async fn stop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill().await;
            let _ = c.wait().await;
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
        let mut c = Command::new(&bins().agent);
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
#[allow(dead_code)] // used by the footprint measurement
pub fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}
