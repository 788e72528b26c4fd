//! The on-robot RobOTA agent (SPEC §5).
//!
//! It keeps a plan from the care server cached on disk, runs therapy sessions by interpreting the
//! plan's execution graph with a person at a terminal or a simulated patient, and delivers every
//! session log exactly once through a durable outbox, whatever the network or the power does.
//!
//! - [`config`]: flags, environment, JSON file; [`error`]: fatal errors and exit codes
//! - [`client`]: HTTP to `/api/v1/robot/*`; [`backoff`]: retry delays; [`sync`]: what to send when
//! - [`plan_cache`], [`outbox`], [`journal`], [`state`]: the durable data directory ([`datadir`])
//! - [`interpreter`]: runs a session node by node; [`ranking`]: offline re-ranking
//! - [`patient`]: the interactive terminal and the simulated patient; [`clock`]: session time
//! - [`agent`]: the main loop; [`status`]: the `status` command
#![forbid(unsafe_code)]

pub mod agent;
pub mod backoff;
pub mod client;
pub mod clock;
pub mod config;
pub mod datadir;
pub mod durable;
pub mod error;
pub mod interpreter;
pub mod journal;
pub mod outbox;
pub mod patient;
pub mod plan_cache;
pub mod ranking;
pub mod state;
pub mod status;
pub mod sync;

pub use error::{AgentError, Exit};

/// Run the parsed command line; returns the exit code.
pub fn main_with(cli: config::Cli) -> Exit {
    let result = (|| -> error::Result<()> {
        let settings = config::Settings::resolve(&cli.common)?;
        match cli.command.unwrap_or(config::Command::Run(config::RunArgs {
            speed: 1.0,
            drain_secs: 120.0,
            ..Default::default()
        })) {
            config::Command::Run(args) => agent::run(&settings, &args),
            config::Command::Sync => agent::sync_once(&settings),
            config::Command::Status { json } => {
                let dir = datadir::DataDir::at(&settings.data_dir);
                if !dir.root().is_dir() {
                    return Err(AgentError::data_dir(
                        dir.root(),
                        std::io::Error::new(std::io::ErrorKind::NotFound, "no such directory"),
                    ));
                }
                let st = status::read(&dir).map_err(|e| AgentError::data_dir(dir.root(), e))?;
                if json {
                    println!(
                        "{}",
                        serde_json::to_string_pretty(&st)
                            .map_err(|e| AgentError::Internal(e.to_string()))?
                    );
                } else {
                    print!("{st}");
                }
                Ok(())
            }
        }
    })();
    match result {
        Ok(()) => Exit::Ok,
        Err(e) => {
            eprintln!("robot-agent: {e}");
            e.exit()
        }
    }
}
