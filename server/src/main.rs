//! The `server` binary: parse the command line, then run the server or an admin command.
use clap::Parser;

/// mimalloc instead of glibc's malloc (issue 14): malloc and free were a seventh of a plan poll's
/// CPU under glibc, and the engine allocates as much (a job's final fit took 390–410 ms under
/// glibc, 250–280 ms under mimalloc, on `bench-jobs 24`). It keeps freed memory longer: peak RSS
/// rose from 170 to about 240 MB there; `MIMALLOC_PURGE_DELAY=0` in the environment returns it
/// at once (190 MB at the same speed). README: "Memory allocator".
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let logs = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("ROBOTA_LOG")
                .unwrap_or_else(|_| "info,sqlx=warn,tower_http=info".into()),
        )
        .with_writer(std::io::stderr)
        // Colours only on a terminal: log files and collectors get plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()));
    // One JSON object per line (with the request span's fields) for a log collector.
    if std::env::var("ROBOTA_LOG_FORMAT").is_ok_and(|f| f == "json") {
        logs.json().init();
    } else {
        logs.init();
    }
    let cli = server::config::Cli::parse();
    server::commands::run(cli).await
}
