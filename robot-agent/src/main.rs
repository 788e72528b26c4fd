//! The on-robot RobOTA agent: see the crate documentation of `robot_agent` and the README.
use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = robot_agent::config::Cli::parse();
    std::process::ExitCode::from(robot_agent::main_with(cli).code())
}
