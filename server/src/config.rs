//! Service configuration: one struct filled from command-line flags and the environment.
use std::net::SocketAddr;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::db::Location;

/// The `server` command line.
#[derive(Debug, Parser)]
#[command(name = "server", version, about = "RobOTA care server")]
pub struct Cli {
    #[command(flatten)]
    pub config: Config,
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// Admin subcommands; without one the server runs.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Create a staff user and print a one-time password.
    CreateUser {
        /// Login name.
        #[arg(long)]
        username: String,
        /// `admin`, `therapist` or `caregiver`.
        #[arg(long)]
        role: String,
        /// Name shown on pages (defaults to the username).
        #[arg(long)]
        display_name: Option<String>,
    },
    /// Create a personal API token for a staff user and print it (shown once).
    CreateToken {
        /// The user the token acts as.
        #[arg(long)]
        username: String,
        /// A label for the token.
        #[arg(long, default_value = "cli")]
        name: String,
    },
    /// Run the inference workers (`--workers`, at least one) without the HTTP listener, beside
    /// servers that only queue jobs (`--workers 0`) on the same PostgreSQL database.
    Worker,
    /// Write a consistent copy of the database to FILE (SQLite `VACUUM INTO`).
    Backup {
        /// Destination file; must not exist.
        file: PathBuf,
    },
    /// Copy a clinic from its SQLite file into an empty PostgreSQL database (the file is only
    /// read; `--db` is not used). Prints the rows per table, counted on both sides before the
    /// commit.
    MigrateToPostgres {
        /// The SQLite database file (stop its server first: later writes are not copied).
        #[arg(long)]
        from: PathBuf,
        /// The PostgreSQL database, `postgres://user:password@host/database`: migrated, and
        /// refused unless it holds no clinic data yet. Checked by the command, not here: clap
        /// would quote a value it refuses, password and all.
        #[arg(long)]
        to: String,
    },
}

/// Settings of a running server. Every field is a flag and an environment variable.
#[derive(Debug, Clone, Args)]
pub struct Config {
    /// Address to listen on; port 0 picks a free port.
    #[arg(long, env = "ROBOTA_LISTEN", default_value = "127.0.0.1:8080")]
    pub listen: SocketAddr,
    /// SQLite database file (created with its directory when missing), or a PostgreSQL URL
    /// (`postgres://user:password@host/database`; its password is never logged).
    #[arg(long, env = "ROBOTA_DB", default_value = "./data/robota.db")]
    pub db: Location,
    /// Seed demo data into an empty database and write `demo-credentials.json` beside it.
    #[arg(long, env = "ROBOTA_DEMO", default_value_t = false)]
    pub demo: bool,
    /// Mark cookies `Secure` (needs HTTPS). Off by default for http://127.0.0.1.
    #[arg(long, env = "ROBOTA_SECURE_COOKIES", default_value_t = false)]
    pub secure_cookies: bool,
    /// Largest accepted request body in bytes.
    #[arg(long, env = "ROBOTA_MAX_BODY_BYTES", default_value_t = 1024 * 1024)]
    pub max_body_bytes: usize,
    /// Seconds a request may take before it is answered 408.
    #[arg(long, env = "ROBOTA_REQUEST_TIMEOUT_S", default_value_t = 30)]
    pub request_timeout_s: u64,
    /// Connections served at once; further ones wait in the listen backlog. Keep it well below
    /// the open-files limit (`ulimit -n`), which also covers the database and log files.
    #[arg(long, env = "ROBOTA_MAX_CONNECTIONS", default_value_t = 512)]
    pub max_connections: usize,
    /// Seconds a client has to send a request's headers, and the longest a kept-alive
    /// connection may sit idle between requests; the connection is closed beyond it.
    #[arg(long, env = "ROBOTA_HEADER_TIMEOUT_S", default_value_t = 10)]
    pub header_timeout_s: u64,
    /// Seconds a connection may move no byte either way (a client that stops reading a response
    /// or sending a body) before it is closed. Keep it above --request-timeout-s.
    #[arg(long, env = "ROBOTA_IDLE_TIMEOUT_S", default_value_t = 60)]
    pub idle_timeout_s: u64,
    /// Failed logins allowed per client address and username within the window.
    #[arg(long, env = "ROBOTA_LOGIN_MAX_FAILURES", default_value_t = 5)]
    pub login_max_failures: u32,
    /// Failed logins allowed per username, from all addresses together, within the window.
    #[arg(long, env = "ROBOTA_LOGIN_MAX_FAILURES_PER_USER", default_value_t = 10)]
    pub login_max_failures_per_user: u32,
    /// Failed logins allowed per client address, at all usernames together, within the window.
    #[arg(
        long,
        env = "ROBOTA_LOGIN_MAX_FAILURES_PER_ADDRESS",
        default_value_t = 20
    )]
    pub login_max_failures_per_address: u32,
    /// Length of the login rate-limit window in seconds.
    #[arg(long, env = "ROBOTA_LOGIN_WINDOW_S", default_value_t = 300)]
    pub login_window_s: u64,
    /// Hours a browser session lasts.
    #[arg(long, env = "ROBOTA_SESSION_HOURS", default_value_t = 12)]
    pub session_hours: i64,
    /// Directory of static assets served at /static.
    #[arg(long, env = "ROBOTA_STATIC_DIR", default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/../web/static"))]
    pub static_dir: PathBuf,
    /// Inference workers (blocking threads); default: one per core.
    #[arg(long, env = "ROBOTA_WORKERS")]
    pub workers: Option<usize>,
    /// Seconds a running job stays its worker's without a renewal (renewed every third of it).
    /// On PostgreSQL a job whose worker died runs again on another worker after this.
    #[arg(long, env = "ROBOTA_JOB_LEASE_S", default_value_t = 60,
          value_parser = clap::value_parser!(u64).range(1..=86_400))]
    pub job_lease_s: u64,
    /// Diagnostics: cap the QP solver's iterations (1 makes every inference fail).
    #[arg(long, env = "ROBOTA_SOLVER_MAX_ITER", hide = true)]
    pub solver_max_iter: Option<u32>,
    /// Rungs of the prediction experiment's ladder of training sizes (thesis Fig. 5.3).
    #[arg(long, env = "ROBOTA_PREDICTION_POINTS", default_value_t = 24)]
    pub prediction_points: usize,
    /// Patients whose served plan is kept in memory (about 10 kB each); beyond it a poll of
    /// another patient drops one and recomputes it when polled again.
    #[arg(long, env = "ROBOTA_PLAN_CACHE_ENTRIES", default_value_t = 10_000)]
    pub plan_cache_entries: usize,
    /// Diagnostics: compute every plan and read every robot token from the database, keeping
    /// nothing in memory (the tests compare the two).
    #[arg(long, env = "ROBOTA_NO_CACHE", hide = true, default_value_t = false)]
    pub no_cache: bool,
}

impl Config {
    /// Defaults for a server on `127.0.0.1:0` over the given database file (tests use this).
    /// `--workers`, or one per core.
    pub fn worker_count(&self) -> usize {
        self.workers
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
    }

    pub fn for_db(db: impl Into<Location>) -> Self {
        let cli = Cli::parse_from(["server"]);
        Config {
            listen: "127.0.0.1:0".parse().expect("valid address"),
            db: db.into(),
            ..cli.config
        }
    }
}
