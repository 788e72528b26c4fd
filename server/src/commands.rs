//! What the `server` binary does: serve, or run an admin command (create-user, create-token,
//! backup, migrate-to-postgres) against the database.
use std::io::Write;

use anyhow::Context;

use crate::config::{Cli, Command, Config};
use crate::domain::Role;
use crate::service::users;
use crate::startup::Application;
use crate::{db, demo, demo_history, to_postgres};

/// Runs the parsed command line.
pub async fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        None => serve(cli.config).await,
        Some(Command::CreateUser {
            username,
            role,
            display_name,
        }) => {
            let role = Role::parse(&role).map_err(anyhow::Error::msg)?;
            let pool = db::connect(&cli.config.db).await?;
            let mut conn = pool.acquire().await?;
            let (user, password) =
                users::insert_one_time(&mut conn, &username, display_name.as_deref(), role)
                    .await
                    .map_err(|e| anyhow::anyhow!("{}", e.body().message))?;
            println!("created {} `{}`", user.role, user.username);
            println!("one-time password: {password}");
            Ok(())
        }
        Some(Command::CreateToken { username, name }) => {
            let pool = db::connect(&cli.config.db).await?;
            let mut conn = pool.acquire().await?;
            let user = db::users::find_by_username(&mut conn, &username.to_ascii_lowercase())
                .await?
                .with_context(|| format!("no user `{username}`"))?;
            let token = users::issue_token(&mut conn, user.id, &name)
                .await
                .map_err(|e| anyhow::anyhow!("{}", e.body().message))?;
            println!("{}", token.token);
            Ok(())
        }
        Some(Command::Worker) => work(cli.config).await,
        Some(Command::Backup { file }) => {
            let pool = db::connect(&cli.config.db).await?;
            let mut conn = pool.acquire().await?;
            db::backup(&mut conn, &file).await?;
            println!("backup written to {}", file.display());
            Ok(())
        }
        Some(Command::MigrateToPostgres { from, to }) => {
            let to = match to.parse::<db::Location>() {
                Ok(to @ db::Location::Postgres(_)) => {
                    to.check().map_err(|e| anyhow::anyhow!("--to: {e}"))?;
                    to
                }
                Ok(db::Location::Sqlite(_)) => anyhow::bail!("--to: expected a postgres:// URL"),
                Err(e) => anyhow::bail!("--to: {e}"),
            };
            // `to` prints without its password (`Location`'s Display).
            println!("copying {} to {to}", from.display());
            let report = to_postgres::migrate(&from, &to).await?;
            println!("{report}");
            println!("committed: the clinic is in {to}");
            Ok(())
        }
    }
}

/// `server worker`: the job workers alone, until Ctrl-C or SIGTERM. A job cut off by the stop
/// runs again (SQLite: at the next start; PostgreSQL: on any worker once its lease runs out).
async fn work(config: Config) -> anyhow::Result<()> {
    let workers = config.worker_count();
    anyhow::ensure!(workers > 0, "`server worker` needs --workers of at least 1");
    let pool = db::connect(&config.db).await?;
    let settings = crate::inference::JobSettings::from_config(&config);
    crate::inference::start(pool.clone(), Default::default(), settings, workers).await?;
    tracing::info!(db = %config.db, workers, "inference workers running");
    // Scripts and tests read this line to know the workers run.
    println!("working with {workers} workers");
    std::io::stdout().flush().ok();
    crate::startup::shutdown_signal().await;
    pool.close().await;
    Ok(())
}

async fn serve(config: Config) -> anyhow::Result<()> {
    let demo_mode = config.demo;
    let db_path = config.db.clone();
    let app = Application::build(config).await?;
    let base_url = format!("http://{}:{}", app_host(&app), app.port());
    if demo_mode {
        let path = demo::credentials_path(&db_path);
        match demo::seed(&app.state().db, &base_url).await? {
            Some(creds) => {
                demo::write_credentials(&path, &creds)?;
                let state = app.state();
                let sessions =
                    demo_history::simulate_history(&state.db, &creds, &state.jobs).await?;
                println!(
                    "simulated {sessions} sessions over the last {} days; inference is running",
                    demo_history::DAYS
                );
                println!("demo data seeded; logins (also in {}):", path.display());
                for s in &creds.staff {
                    println!(
                        "  {:<10} {:<10} password {}",
                        s.role, s.username, s.password
                    );
                }
            }
            None => println!(
                "database already has users; demo data not seeded (credentials, if any: {})",
                path.display()
            ),
        }
    }
    tracing::info!(db = %db_path, "listening on {base_url}");
    // Scripts and tests read this line to learn the port (the listen port may be 0).
    println!("listening on {base_url}");
    std::io::stdout().flush().ok();
    app.run_until_stopped().await
}

fn app_host(app: &Application) -> String {
    let ip = app.state().config.listen.ip();
    if ip.is_unspecified() {
        "127.0.0.1".into()
    } else if ip.is_ipv6() {
        format!("[{ip}]")
    } else {
        ip.to_string()
    }
}
