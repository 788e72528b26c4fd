//! Configuration: command-line flags, environment variables and an optional JSON file.
//!
//! Precedence is flag, then environment (clap reads both), then the file, then the default. The
//! token is never printed; `Debug` of [`Settings`] redacts it.
use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Duration;

use clap::{Args, Parser, Subcommand};
use serde::Deserialize;

use crate::client::{Url, parse_server_url};
use crate::error::{AgentError, Result};

/// Default data directory on a robot.
pub const DEFAULT_DATA_DIR: &str = "/var/lib/robota-agent";

/// The command line.
#[derive(Debug, Parser)]
#[command(
    name = "robot-agent",
    version,
    about = "The on-robot RobOTA agent: runs therapy sessions and keeps them in step with the care server"
)]
pub struct Cli {
    /// Options shared by every command.
    #[command(flatten)]
    pub common: CommonArgs,
    /// What to do (default: `run`).
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// Options shared by every command.
#[derive(Debug, Clone, Default, Args)]
pub struct CommonArgs {
    /// JSON configuration file with any of: server, token, token_file, data_dir, poll_secs,
    /// heartbeat_secs, timeout_secs, max_backoff_secs, menu_size.
    #[arg(long, env = "ROBOTA_CONFIG", global = true)]
    pub config: Option<PathBuf>,
    /// Base URL of the care server, e.g. https://care.example.org
    #[arg(long, env = "ROBOTA_SERVER", global = true)]
    pub server: Option<String>,
    /// The robot's bearer token (prefer --token-file: the environment and the command line can be
    /// read by other local users).
    #[arg(long, env = "ROBOTA_TOKEN", global = true, hide_env_values = true)]
    pub token: Option<String>,
    /// File holding the robot's bearer token.
    #[arg(long, env = "ROBOTA_TOKEN_FILE", global = true)]
    pub token_file: Option<PathBuf>,
    /// Where the plan cache, outbox and journal live [default: /var/lib/robota-agent].
    #[arg(long, env = "ROBOTA_DATA_DIR", global = true)]
    pub data_dir: Option<PathBuf>,
    /// Seconds between plan polls [default: 60].
    #[arg(long, env = "ROBOTA_POLL_SECS", global = true)]
    pub poll_secs: Option<f64>,
    /// Seconds between heartbeats [default: 300].
    #[arg(long, env = "ROBOTA_HEARTBEAT_SECS", global = true)]
    pub heartbeat_secs: Option<f64>,
    /// HTTP request timeout in seconds [default: 20].
    #[arg(long, env = "ROBOTA_TIMEOUT_SECS", global = true)]
    pub timeout_secs: Option<f64>,
    /// Longest retry delay in seconds after failures [default: 300].
    #[arg(long, env = "ROBOTA_MAX_BACKOFF_SECS", global = true)]
    pub max_backoff_secs: Option<f64>,
    /// Options the patient's short menu shows before "Something else…" (interactive) [default: 4].
    #[arg(long, env = "ROBOTA_MENU_SIZE", global = true)]
    pub menu_size: Option<usize>,
}

/// The commands.
#[derive(Debug, Clone, Subcommand)]
pub enum Command {
    /// Run: stay in sync with the server and run sessions with a patient (interactive or
    /// simulated); with neither, only sync (upload, poll, heartbeat).
    Run(RunArgs),
    /// One sync round (upload queued logs, fetch the plan, heartbeat), then exit.
    Sync,
    /// Print the cached plan, queued and rejected sessions and the last server contact.
    Status {
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// Options of `run`.
#[derive(Debug, Clone, Default, Args)]
pub struct RunArgs {
    /// A person at this terminal is the patient.
    #[arg(long, conflicts_with = "simulate")]
    pub interactive: bool,
    /// A simulated patient: a preset name or a JSON file of traits.
    #[arg(long, value_name = "PRESET|FILE")]
    pub simulate: Option<String>,
    /// Seed of the simulated patient (default: random).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Session clock acceleration, e.g. 1000 makes a 600 s session take 0.6 s.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Run this many sessions, upload them, then exit (default: keep going).
    #[arg(long)]
    pub sessions: Option<u64>,
    /// Session seconds to wait between simulated sessions (accelerated by --speed).
    #[arg(long, default_value_t = 0.0)]
    pub session_gap: f64,
    /// After the last session, keep trying to upload for this many seconds before exiting with
    /// code 75 (logs stay queued on disk).
    #[arg(long, default_value_t = 120.0)]
    pub drain_secs: f64,
}

/// The optional JSON configuration file.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileConfig {
    server: Option<String>,
    token: Option<String>,
    token_file: Option<PathBuf>,
    data_dir: Option<PathBuf>,
    poll_secs: Option<f64>,
    heartbeat_secs: Option<f64>,
    timeout_secs: Option<f64>,
    max_backoff_secs: Option<f64>,
    menu_size: Option<usize>,
}

/// Settings after merging flags, environment, file and defaults; server and token not yet checked.
#[derive(Clone)]
pub struct Settings {
    /// Server URL as given.
    pub server: Option<String>,
    token: Option<String>,
    /// Token file.
    pub token_file: Option<PathBuf>,
    /// Data directory.
    pub data_dir: PathBuf,
    /// Poll interval.
    pub poll: Duration,
    /// Heartbeat interval.
    pub heartbeat: Duration,
    /// HTTP timeout.
    pub timeout: Duration,
    /// Backoff cap.
    pub max_backoff: Duration,
    /// Options on the patient's short menu.
    pub menu_size: usize,
}

impl fmt::Debug for Settings {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Settings")
            .field("server", &self.server)
            .field("token", &self.token.as_ref().map(|_| "<redacted>"))
            .field("token_file", &self.token_file)
            .field("data_dir", &self.data_dir)
            .field("poll", &self.poll)
            .field("heartbeat", &self.heartbeat)
            .field("timeout", &self.timeout)
            .field("max_backoff", &self.max_backoff)
            .field("menu_size", &self.menu_size)
            .finish()
    }
}

fn secs(name: &str, v: Option<f64>, default: f64) -> Result<Duration> {
    let v = v.unwrap_or(default);
    if !v.is_finite() || v <= 0.0 || v > 86_400.0 * 7.0 {
        return Err(AgentError::BadConfig(format!(
            "{name} must be a positive number of seconds, got {v}"
        )));
    }
    Ok(Duration::from_secs_f64(v))
}

/// The short menu's size: 1 to 16 options (a longer "short" menu is the staff list again).
fn menu_size(v: Option<usize>) -> Result<usize> {
    let n = v.unwrap_or(crate::patient::interactive::DEFAULT_MENU_SIZE);
    if !(1..=16).contains(&n) {
        return Err(AgentError::BadConfig(format!(
            "menu_size must be 1 to 16 options, got {n}"
        )));
    }
    Ok(n)
}

impl Settings {
    /// Merge `args` over the file it names (if any) over the defaults.
    pub fn resolve(args: &CommonArgs) -> Result<Settings> {
        let file = match &args.config {
            Some(path) => read_file_config(path)?,
            None => FileConfig::default(),
        };
        Ok(Settings {
            server: args.server.clone().or(file.server),
            token: args.token.clone().or(file.token),
            token_file: args.token_file.clone().or(file.token_file),
            data_dir: args
                .data_dir
                .clone()
                .or(file.data_dir)
                .unwrap_or_else(|| DEFAULT_DATA_DIR.into()),
            poll: secs("poll_secs", args.poll_secs.or(file.poll_secs), 60.0)?,
            heartbeat: secs(
                "heartbeat_secs",
                args.heartbeat_secs.or(file.heartbeat_secs),
                300.0,
            )?,
            timeout: secs(
                "timeout_secs",
                args.timeout_secs.or(file.timeout_secs),
                20.0,
            )?,
            max_backoff: secs(
                "max_backoff_secs",
                args.max_backoff_secs.or(file.max_backoff_secs),
                300.0,
            )?,
            menu_size: menu_size(args.menu_size.or(file.menu_size))?,
        })
    }

    /// The server URL, checked.
    pub fn server_url(&self) -> Result<Url> {
        let raw = self
            .server
            .as_deref()
            .ok_or_else(|| AgentError::BadServerUrl {
                url: String::new(),
                reason: "no server given (--server or ROBOTA_SERVER)".into(),
            })?;
        parse_server_url(raw)
    }

    /// The token: given directly, or read from the token file (surrounding whitespace trimmed).
    pub fn token(&self) -> Result<String> {
        let token = match (&self.token, &self.token_file) {
            (Some(t), _) => t.trim().to_string(),
            (None, Some(path)) => fs::read_to_string(path)
                .map_err(|e| {
                    AgentError::NoToken(format!("cannot read token file {}: {e}", path.display()))
                })?
                .trim()
                .to_string(),
            (None, None) => {
                return Err(AgentError::NoToken(
                    "give --token-file / ROBOTA_TOKEN_FILE (or --token / ROBOTA_TOKEN)".into(),
                ));
            }
        };
        if token.is_empty() {
            return Err(AgentError::NoToken("the token is empty".into()));
        }
        if token.chars().any(|c| c.is_whitespace() || c.is_control()) {
            return Err(AgentError::NoToken(
                "the token contains whitespace or control characters".into(),
            ));
        }
        Ok(token)
    }
}

fn read_file_config(path: &Path) -> Result<FileConfig> {
    let text = fs::read_to_string(path).map_err(|e| {
        AgentError::BadConfig(format!("cannot read config file {}: {e}", path.display()))
    })?;
    serde_json::from_str(&text)
        .map_err(|e| AgentError::BadConfig(format!("config file {}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Exit;

    fn parse(args: &[&str]) -> Cli {
        Cli::try_parse_from(std::iter::once("robot-agent").chain(args.iter().copied())).unwrap()
    }

    #[test]
    fn the_menu_size_defaults_to_four_and_is_checked() {
        let s = Settings::resolve(&parse(&["status"]).common).unwrap();
        assert_eq!(s.menu_size, 4);
        let s = Settings::resolve(&parse(&["--menu-size", "6", "status"]).common).unwrap();
        assert_eq!(s.menu_size, 6);
        let e = Settings::resolve(&parse(&["--menu-size", "0", "status"]).common).unwrap_err();
        assert_eq!(e.exit(), Exit::BadConfig);
        assert!(e.to_string().contains("menu_size"), "{e}");
    }

    #[test]
    fn flags_win_over_the_file_and_the_file_over_defaults() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("agent.json");
        fs::write(
            &file,
            r#"{"server": "http://file:1", "poll_secs": 5, "data_dir": "/from/file"}"#,
        )
        .unwrap();
        let cli = parse(&[
            "--config",
            file.to_str().unwrap(),
            "--server",
            "http://flag:2",
            "status",
        ]);
        let s = Settings::resolve(&cli.common).unwrap();
        assert_eq!(s.server.as_deref(), Some("http://flag:2"));
        assert_eq!(s.poll, Duration::from_secs(5));
        assert_eq!(s.data_dir, PathBuf::from("/from/file"));
        assert_eq!(s.heartbeat, Duration::from_secs(300));
    }

    #[test]
    fn an_unknown_key_in_the_file_is_a_config_error() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("agent.json");
        fs::write(&file, r#"{"sever": "http://typo"}"#).unwrap();
        let cli = parse(&["--config", file.to_str().unwrap()]);
        let e = Settings::resolve(&cli.common).unwrap_err();
        assert_eq!(e.exit(), Exit::BadConfig);
        assert!(e.to_string().contains("sever"), "{e}");
    }

    #[test]
    fn the_token_file_is_read_and_trimmed() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("token");
        fs::write(&file, "rbt_abc123\n").unwrap();
        let cli = parse(&["--token-file", file.to_str().unwrap()]);
        assert_eq!(
            Settings::resolve(&cli.common).unwrap().token().unwrap(),
            "rbt_abc123"
        );
    }

    #[test]
    fn a_missing_token_or_token_file_has_its_own_exit_code() {
        let s = Settings::resolve(&parse(&[]).common).unwrap();
        assert_eq!(s.token().unwrap_err().exit(), Exit::NoToken);
        let s = Settings::resolve(&parse(&["--token-file", "/nonexistent/token"]).common).unwrap();
        assert_eq!(s.token().unwrap_err().exit(), Exit::NoToken);
    }

    #[test]
    fn a_bad_or_missing_server_url_has_its_own_exit_code() {
        let s = Settings::resolve(&parse(&["--server", "localhost:8080"]).common).unwrap();
        assert_eq!(s.server_url().unwrap_err().exit(), Exit::BadServerUrl);
        let s = Settings::resolve(&parse(&[]).common).unwrap();
        assert_eq!(s.server_url().unwrap_err().exit(), Exit::BadServerUrl);
    }

    #[test]
    fn nonsense_intervals_are_refused() {
        let s = Settings::resolve(&parse(&["--poll-secs", "0"]).common);
        assert_eq!(s.unwrap_err().exit(), Exit::BadConfig);
    }

    #[test]
    fn the_token_never_appears_in_debug_output() {
        let s = Settings::resolve(&parse(&["--token", "rbt_secret"]).common).unwrap();
        assert!(!format!("{s:?}").contains("rbt_secret"));
    }

    #[test]
    fn run_options_parse() {
        let cli = parse(&[
            "run",
            "--simulate",
            "diligent",
            "--speed",
            "1000",
            "--sessions",
            "3",
            "--seed",
            "7",
        ]);
        let Some(Command::Run(r)) = cli.command else {
            panic!()
        };
        assert_eq!(
            (r.simulate.as_deref(), r.speed, r.sessions, r.seed),
            (Some("diligent"), 1000.0, Some(3), Some(7))
        );
        assert!(
            Cli::try_parse_from(["robot-agent", "run", "--interactive", "--simulate", "x"])
                .is_err()
        );
    }
}
