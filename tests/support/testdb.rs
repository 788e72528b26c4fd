//! The database a test's server runs on. By default a SQLite file in the test's own temporary
//! directory; with `ROBOTA_TEST_DB=postgres`, a fresh database in a PostgreSQL cluster that this
//! test process starts by itself ([`cluster`]: `initdb` and `pg_ctl` into a temporary directory,
//! on a free port of 127.0.0.1, as the `postgres` user when the tests run as root), one cluster
//! per test binary, one database per test. A watcher process stops the cluster and removes its
//! directory when the test process exits, however it exits.
//!
//! Raw SQL a test runs goes through the app's own pool (`TestApp::pool`, an `AnyPool`) with
//! `$1` placeholders, so it runs on either backend.
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

use server::db::Location;
use sqlx::Connection;

/// Which backend the tests run the server on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TestBackend {
    Sqlite,
    Postgres,
}

/// `ROBOTA_TEST_DB`: unset, empty or `sqlite` for SQLite, `postgres` for PostgreSQL.
pub fn test_backend() -> TestBackend {
    match std::env::var("ROBOTA_TEST_DB").as_deref() {
        Ok("postgres") | Ok("postgresql") | Ok("pg") => TestBackend::Postgres,
        Ok("") | Ok("sqlite") | Err(_) => TestBackend::Sqlite,
        Ok(other) => panic!("ROBOTA_TEST_DB={other}: expected `sqlite` or `postgres`"),
    }
}

/// A fresh, empty database for one test: `dir/robota.db`, or a new PostgreSQL database.
pub async fn fresh_db(dir: &Path) -> Location {
    match test_backend() {
        TestBackend::Sqlite => Location::Sqlite(dir.join("robota.db")),
        TestBackend::Postgres => cluster().create_database().await,
    }
}

/// A fresh, empty PostgreSQL database whatever `ROBOTA_TEST_DB` says (the cluster starts at the
/// first call): for tests that need both backends at once, such as moving a clinic from its
/// SQLite file into PostgreSQL.
pub async fn fresh_postgres_db() -> Location {
    cluster().create_database().await
}

/// The database of `dir`, the same at every call (a server restarted over `dir` finds its
/// data): `dir/robota.db`, or a PostgreSQL database made at the first call and named in
/// `dir/postgres-url`.
pub async fn db_for_dir(dir: &Path) -> Location {
    if test_backend() == TestBackend::Sqlite {
        return Location::Sqlite(dir.join("robota.db"));
    }
    let named = dir.join("postgres-url");
    if let Ok(url) = std::fs::read_to_string(&named) {
        return Location::Postgres(url);
    }
    let db = cluster().create_database().await;
    if let Location::Postgres(url) = &db {
        std::fs::write(&named, url).expect("postgres-url");
    }
    db
}

/// A running PostgreSQL cluster owned by this test process.
pub struct Cluster {
    port: u16,
    password: String,
}

/// The test user, the cluster's superuser.
const USER: &str = "robota";

/// The cluster of this test process, started at the first call.
pub fn cluster() -> &'static Cluster {
    static CLUSTER: OnceLock<Result<Cluster, String>> = OnceLock::new();
    CLUSTER
        .get_or_init(start_cluster)
        .as_ref()
        .unwrap_or_else(|e| panic!("starting PostgreSQL for the tests: {e}"))
}

impl Cluster {
    /// A URL of database `name` as the test user.
    pub fn url(&self, name: &str) -> String {
        format!(
            "postgres://{USER}:{}@127.0.0.1:{}/{name}",
            self.password, self.port
        )
    }

    /// The port it listens on (127.0.0.1).
    pub fn port(&self) -> u16 {
        self.port
    }

    /// The cluster's password (tests check it never reaches a log).
    pub fn password(&self) -> &str {
        &self.password
    }

    /// Creates an empty database and names it.
    pub async fn create_database(&self) -> Location {
        let name = format!("t_{}", uuid::Uuid::new_v4().simple());
        let mut admin = sqlx::PgConnection::connect(&self.url("postgres"))
            .await
            .expect("connect to the test cluster");
        sqlx::raw_sql(sqlx::AssertSqlSafe(format!("CREATE DATABASE {name}")))
            .execute(&mut admin)
            .await
            .expect("create database");
        admin.close().await.ok();
        Location::Postgres(self.url(&name))
    }
}

fn start_cluster() -> Result<Cluster, String> {
    let bin = postgres_bin()?;
    let dir = tempfile::Builder::new()
        .prefix("robota-pg-")
        .tempdir()
        .map_err(|e| format!("temp dir: {e}"))?
        .keep();
    let data = dir.join("data");
    let password = uuid::Uuid::new_v4().simple().to_string();
    let pwfile = dir.join("pw");
    std::fs::write(&pwfile, &password).map_err(|e| format!("password file: {e}"))?;
    let as_postgres = is_root();
    if as_postgres {
        // PostgreSQL refuses to run as root; its directory must belong to the user it runs as.
        run(Command::new("chown")
            .args(["-R", "postgres:postgres"])
            .arg(&dir))?;
    }
    let pg = |tool: &str| -> Command {
        let exe = bin.join(tool);
        if as_postgres {
            let mut c = Command::new("runuser");
            c.args(["-u", "postgres", "--"]).arg(exe);
            c
        } else {
            Command::new(exe)
        }
    };
    // C collation: text orders by bytes, as in SQLite (names, times, ids).
    run(pg("initdb")
        .arg("-D")
        .arg(&data)
        .args([
            "-U",
            USER,
            "-A",
            "scram-sha-256",
            "-E",
            "UTF8",
            "--locale=C",
            "--no-sync",
        ])
        .arg(format!("--pwfile={}", pwfile.display())))?;
    let mut last = String::new();
    for _ in 0..5 {
        let port = free_port()?;
        // Test settings: durability off (a crash loses a test database, nothing else).
        let options = format!(
            "-p {port} -k {} -c listen_addresses=127.0.0.1 -c max_connections=300 \
             -c fsync=off -c synchronous_commit=off -c full_page_writes=off",
            dir.display()
        );
        let started = run(pg("pg_ctl")
            .arg("-D")
            .arg(&data)
            .args(["-o", &options, "-l"])
            .arg(dir.join("log"))
            .args(["-w", "start"]));
        match started {
            Ok(()) => {
                watch(&bin, &dir, &data, as_postgres);
                return Ok(Cluster { port, password });
            }
            // Another process may have taken the port between our probe and the start.
            Err(e) => last = e,
        }
    }
    Err(format!(
        "pg_ctl start failed: {last}; log: {}",
        log_tail(&dir)
    ))
}

/// Stops the cluster and removes its directory once this process has exited.
fn watch(bin: &Path, dir: &Path, data: &Path, as_postgres: bool) {
    let stop = format!(
        "{}'{}' -D '{}' -m immediate stop",
        if as_postgres {
            "runuser -u postgres -- "
        } else {
            ""
        },
        bin.join("pg_ctl").display(),
        data.display()
    );
    let script = format!(
        "while kill -0 {pid} 2>/dev/null; do sleep 1; done; {stop} >/dev/null 2>&1; rm -rf '{}'",
        dir.display(),
        pid = std::process::id()
    );
    let spawned = Command::new("sh")
        .args(["-c", &script])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn();
    if let Err(e) = spawned {
        eprintln!("cannot watch the test cluster (stop it by hand: {stop}): {e}");
    }
}

/// The PostgreSQL server programs: `ROBOTA_PG_BIN`, else Debian's newest
/// `/usr/lib/postgresql/<version>/bin`, else `pg_config --bindir`.
fn postgres_bin() -> Result<PathBuf, String> {
    if let Some(dir) = std::env::var_os("ROBOTA_PG_BIN") {
        return Ok(PathBuf::from(dir));
    }
    let debian = std::fs::read_dir("/usr/lib/postgresql")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let version: u32 = e.file_name().to_str()?.parse().ok()?;
            let bin = e.path().join("bin");
            bin.join("initdb").exists().then_some((version, bin))
        })
        .max();
    if let Some((_, bin)) = debian {
        return Ok(bin);
    }
    let out = Command::new("pg_config")
        .arg("--bindir")
        .output()
        .map_err(|_| "no PostgreSQL found: install Debian's `postgresql` or set ROBOTA_PG_BIN")?;
    Ok(PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()))
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false)
}

fn free_port() -> Result<u16, String> {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").map_err(|e| format!("bind: {e}"))?;
    listener
        .local_addr()
        .map(|a| a.port())
        .map_err(|e| format!("local addr: {e}"))
}

fn run(cmd: &mut Command) -> Result<(), String> {
    let out = cmd
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("{cmd:?}: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{:?} failed ({}): {}",
            cmd.get_program(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

fn log_tail(dir: &Path) -> String {
    let log = std::fs::read_to_string(dir.join("log")).unwrap_or_default();
    let lines: Vec<&str> = log.lines().collect();
    lines[lines.len().saturating_sub(10)..].join("\n")
}
