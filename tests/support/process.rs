//! The workspace's binaries as child processes. [`binary`] builds one once per test process with
//! the cargo, profile and target directory of the running tests (like `escargot`: integration
//! tests only get `CARGO_BIN_EXE_*` for their own package). [`ServerCommand`] starts a `server`
//! on 127.0.0.1 and waits for its `listening on http://…` line; the [`ServerProcess`] it returns
//! kills the server when dropped. [`start_worker`] starts a `server worker` (workers, no listener).
use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::OnceLock;
use std::time::Duration;

use anyhow::Context;
use server::db::Location;
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::process::{Child, ChildStderr};

/// A binary of the workspace (each package's binary has the package's name).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bin {
    Server,
    Agent,
}

impl Bin {
    fn name(self) -> &'static str {
        match self {
            Bin::Server => "server",
            Bin::Agent => "robot-agent",
        }
    }

    /// Names a prebuilt binary to use instead of building one (e.g. a release build for
    /// measurements).
    fn override_var(self) -> &'static str {
        match self {
            Bin::Server => "ROBOTA_E2E_SERVER_BIN",
            Bin::Agent => "ROBOTA_E2E_AGENT_BIN",
        }
    }
}

/// Which build of a binary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Profile {
    /// The profile the running tests were built with.
    Current,
    /// `--release`: what a clinic would run.
    Release,
}

/// The path of `bin` built with `profile`, built at the first call in this process. A failed
/// build fails every later call at once instead of building again.
/// `ROBOTA_E2E_SERVER_BIN` / `ROBOTA_E2E_AGENT_BIN` name prebuilt binaries instead.
pub fn binary(bin: Bin, profile: Profile) -> &'static Path {
    static BUILT: [OnceLock<Result<PathBuf, String>>; 4] = [const { OnceLock::new() }; 4];
    let slot = &BUILT[bin as usize * 2 + profile as usize];
    let built = slot.get_or_init(|| match std::env::var_os(bin.override_var()) {
        Some(given) => Ok(PathBuf::from(given)),
        None => build(bin, profile),
    });
    built.as_deref().unwrap_or_else(|e| panic!("{e}"))
}

/// The `server` binary of the tests' profile.
pub fn server_binary() -> &'static Path {
    binary(Bin::Server, Profile::Current)
}

/// The `robot-agent` binary of the tests' profile.
pub fn agent_binary() -> &'static Path {
    binary(Bin::Agent, Profile::Current)
}

fn build(bin: Bin, profile: Profile) -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("current exe: {e}"))?;
    // target/<profile>/deps/<test-binary>
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .ok_or("the test binary is not under target/<profile>/deps")?;
    let target_dir = profile_dir.parent().ok_or("no target dir")?;
    let profile_name = match profile {
        Profile::Release => "release",
        Profile::Current => profile_dir
            .file_name()
            .and_then(|s| s.to_str())
            .ok_or("profile dir name")?,
    };
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = std::process::Command::new(cargo);
    // `--workspace --bins` selects the packages `cargo test --workspace` selects, so cargo
    // unifies dependency features the same way and reuses its artifacts; `-p <bin>` alone would
    // build a second copy of most dependencies (time, and disk a CI machine ran out of).
    cmd.args(["build", "--quiet", "--workspace", "--bins"])
        .arg("--target-dir")
        .arg(target_dir)
        .current_dir(env!("CARGO_MANIFEST_DIR"));
    match profile_name {
        "debug" => {}
        "release" => {
            cmd.arg("--release");
        }
        other => {
            cmd.args(["--profile", other]);
        }
    }
    match cmd.status() {
        Ok(s) if s.success() => {}
        other => {
            return Err(format!(
                "building the {} binary failed: {other:?}",
                bin.name()
            ));
        }
    }
    let path = target_dir.join(profile_name).join(format!(
        "{}{}",
        bin.name(),
        std::env::consts::EXE_SUFFIX
    ));
    if path.exists() {
        Ok(path)
    } else {
        Err(format!("{} missing after build", path.display()))
    }
}

/// How to start a server: `<binary> --db <db> --listen 127.0.0.1:<port> <args>` with
/// `ROBOTA_LOG=warn`, stdin closed, stdout read for the `listening on` line (and drained after),
/// stderr inherited; port 0 and a 60 s limit unless told otherwise.
pub struct ServerCommand {
    binary: OsString,
    db: Location,
    port: u16,
    args: Vec<OsString>,
    env: Vec<(OsString, OsString)>,
    stderr: Option<Stdio>,
    timeout: Duration,
    current_dir: Option<PathBuf>,
}

impl ServerCommand {
    /// A server from `binary` over the database `db` (a SQLite file or a PostgreSQL URL).
    pub fn new(binary: impl AsRef<OsStr>, db: impl Into<Location>) -> ServerCommand {
        ServerCommand {
            binary: binary.as_ref().to_owned(),
            db: db.into(),
            port: 0,
            args: Vec::new(),
            env: vec![("ROBOTA_LOG".into(), "warn".into())],
            stderr: None,
            timeout: Duration::from_secs(60),
            current_dir: None,
        }
    }

    /// Listens on this port instead of a free one (to restart a server where it was).
    pub fn port(mut self, port: u16) -> Self {
        self.port = port;
        self
    }

    pub fn arg(mut self, arg: impl AsRef<OsStr>) -> Self {
        self.args.push(arg.as_ref().to_owned());
        self
    }

    pub fn args<S: AsRef<OsStr>>(mut self, args: impl IntoIterator<Item = S>) -> Self {
        self.args
            .extend(args.into_iter().map(|a| a.as_ref().to_owned()));
        self
    }

    /// Sets an environment variable (a later value for the same key wins, `ROBOTA_LOG` too).
    pub fn env(mut self, key: impl AsRef<OsStr>, value: impl AsRef<OsStr>) -> Self {
        self.env
            .push((key.as_ref().to_owned(), value.as_ref().to_owned()));
        self
    }

    /// Where stderr goes (inherited unless set); `Stdio::piped()` for
    /// [`ServerProcess::take_stderr`].
    pub fn stderr(mut self, stderr: impl Into<Stdio>) -> Self {
        self.stderr = Some(stderr.into());
        self
    }

    /// The server's working directory (where `--demo` on PostgreSQL writes `data/`).
    pub fn current_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.current_dir = Some(dir.into());
        self
    }

    /// How long to wait for the `listening on` line.
    pub fn timeout(mut self, limit: Duration) -> Self {
        self.timeout = limit;
        self
    }

    /// Starts the server and waits until it listens.
    pub async fn try_start(self) -> anyhow::Result<ServerProcess> {
        let mut cmd = tokio::process::Command::new(&self.binary);
        cmd.arg("--db")
            .arg(self.db.to_arg())
            .arg("--listen")
            .arg(format!("127.0.0.1:{}", self.port))
            .args(&self.args)
            .envs(self.env)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(self.stderr.unwrap_or_else(Stdio::inherit))
            .kill_on_drop(true);
        if let Some(dir) = &self.current_dir {
            cmd.current_dir(dir);
        }
        let mut child = cmd
            .spawn()
            .with_context(|| format!("spawn {}", self.binary.to_string_lossy()))?;
        let stdout = child.stdout.take().context("stdout")?;
        let mut lines = BufReader::new(stdout).lines();
        let limit = self.timeout;
        let base = tokio::time::timeout(limit, async {
            while let Some(line) = lines.next_line().await.context("read stdout")? {
                if let Some(url) = line.strip_prefix("listening on ") {
                    return Ok(url.trim().to_string());
                }
            }
            anyhow::bail!("server exited before listening")
        })
        .await
        .with_context(|| format!("server did not start within {limit:?}"))??;
        // Keep draining stdout so the child never blocks on a full pipe.
        tokio::spawn(async move { while let Ok(Some(_)) = lines.next_line().await {} });
        let port = base
            .rsplit(':')
            .next()
            .and_then(|p| p.parse().ok())
            .with_context(|| format!("no port in {base}"))?;
        Ok(ServerProcess { base, port, child })
    }

    /// Like [`ServerCommand::try_start`], panicking when the server does not come up.
    pub async fn start(self) -> ServerProcess {
        self.try_start().await.unwrap_or_else(|e| panic!("{e:#}"))
    }
}

/// A running server process; dropping it kills the process.
pub struct ServerProcess {
    /// `http://127.0.0.1:<port>`, as the server printed it.
    pub base: String,
    pub port: u16,
    child: Child,
}

impl ServerProcess {
    /// Starts `server --db <db> --listen 127.0.0.1:0 <extra>` and waits until it listens.
    pub async fn start(db: impl Into<Location>, extra: &[&str]) -> ServerProcess {
        ServerProcess::command(db).args(extra).start().await
    }

    /// The tests' `server` binary over `db`, to adjust before starting.
    pub fn command(db: impl Into<Location>) -> ServerCommand {
        ServerCommand::new(server_binary(), db)
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{}", self.base, path)
    }

    /// The process id, while it runs.
    pub fn pid(&self) -> Option<u32> {
        self.child.id()
    }

    /// The read end of stderr, once, when started with `stderr(Stdio::piped())`.
    pub fn take_stderr(&mut self) -> Option<ChildStderr> {
        self.child.stderr.take()
    }

    /// Kills the process at once (SIGKILL), as a crash would, and reaps it.
    pub async fn kill(mut self) {
        self.child.kill().await.expect("kill server");
    }

    /// Asks the process to stop (SIGTERM) and waits for it up to 10 s, then kills it.
    pub async fn stop(self) {
        self.stop_within(Duration::from_secs(10)).await;
    }

    /// Asks the process to stop (SIGTERM) and waits for it up to `grace`, then kills it.
    pub async fn stop_within(mut self, grace: Duration) {
        #[cfg(unix)]
        if let Some(pid) = self.child.id() {
            let _ = std::process::Command::new("kill")
                .arg(pid.to_string())
                .status();
        }
        let _ = tokio::time::timeout(grace, self.child.wait()).await;
        let _ = self.child.kill().await;
    }
}

/// Starts `server --db <db> <args> worker` (inference workers without an HTTP listener, beside
/// servers over the same PostgreSQL database) with `ROBOTA_LOG=<log>` and stderr to `stderr`,
/// and waits (60 s at most) until it says it works. The child is killed when dropped.
pub async fn start_worker(db: &Location, args: &[&str], log: &str, stderr: Stdio) -> Child {
    start_worker_of(server_binary(), db, args, log, stderr).await
}

/// [`start_worker`] of the server binary `bin` (a benchmark's release build).
pub async fn start_worker_of(
    bin: &Path,
    db: &Location,
    args: &[&str],
    log: &str,
    stderr: Stdio,
) -> Child {
    let mut child = tokio::process::Command::new(bin)
        .arg("--db")
        .arg(db.to_arg())
        .args(args)
        .arg("worker")
        .env("ROBOTA_LOG", log)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(stderr)
        .kill_on_drop(true)
        .spawn()
        .expect("spawn server worker");
    let mut lines = BufReader::new(child.stdout.take().expect("stdout")).lines();
    let said = tokio::time::timeout(Duration::from_secs(60), async {
        while let Ok(Some(line)) = lines.next_line().await {
            if line.starts_with("working with") {
                return true;
            }
        }
        false
    })
    .await;
    assert_eq!(said.ok(), Some(true), "server worker did not start");
    // Keep draining stdout so the child never blocks on a full pipe.
    tokio::spawn(async move { while let Ok(Some(_)) = lines.next_line().await {} });
    child
}

/// Runs an admin command to completion (`server --db <db> <args>`, `ROBOTA_LOG=<log>`), asserting
/// it succeeds; returns its stdout and stderr.
pub async fn run_admin(db: impl Into<Location>, args: &[&str], log: &str) -> (String, String) {
    let out = tokio::process::Command::new(server_binary())
        .arg("--db")
        .arg(db.into().to_arg())
        .args(args)
        .env("ROBOTA_LOG", log)
        .output()
        .await
        .expect("run the server binary");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?}: {stderr}");
    (String::from_utf8_lossy(&out.stdout).into_owned(), stderr)
}
