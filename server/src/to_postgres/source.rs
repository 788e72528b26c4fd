//! The SQLite file to copy: opened read-only (the copy never changes it) and accepted only if
//! it is a RobOTA database whose migrations are exactly this binary's, since the PostgreSQL
//! tables it goes into are the ones those migrations define.
use std::path::Path;

use anyhow::Context;
use sqlx::migrate::Migrator;
use sqlx::sqlite::SqliteConnectOptions;
use sqlx::{ConnectOptions, SqliteConnection};

/// Opens `path` read-only and checks it; the connection is the copy's source.
pub async fn open(path: &Path, migrator: &Migrator) -> anyhow::Result<SqliteConnection> {
    let shown = path.display();
    anyhow::ensure!(path.is_file(), "{shown}: no such file");
    let mut conn = SqliteConnectOptions::new()
        .filename(path)
        .read_only(true)
        // No WAL or journal files are created for a database that is not there.
        .create_if_missing(false)
        .connect()
        .await
        .with_context(|| format!("opening {shown}"))?;
    // SQLite reads the header only at the first query: this is where another file fails.
    let tables: Vec<String> =
        sqlx::query_scalar("SELECT name FROM sqlite_master WHERE type = 'table'")
            .fetch_all(&mut conn)
            .await
            .map_err(|e| anyhow::anyhow!("{shown} is not a SQLite database ({e})"))?;
    for needed in [super::schema::MIGRATIONS_TABLE, "users", "patients"] {
        anyhow::ensure!(
            tables.iter().any(|t| t == needed),
            "{shown} is not a RobOTA database: it has no `{needed}` table"
        );
    }
    check_migrations(&mut conn, migrator)
        .await
        .with_context(|| format!("{shown} cannot be copied by this server"))?;
    Ok(conn)
}

/// A migration as `_sqlx_migrations` records it.
#[derive(sqlx::FromRow)]
struct Applied {
    version: i64,
    description: String,
    success: bool,
    checksum: Vec<u8>,
}

/// The file's applied migrations must be this binary's, each unchanged: a file behind would
/// miss columns the PostgreSQL tables require, one ahead has tables or columns this binary
/// would drop.
async fn check_migrations(conn: &mut SqliteConnection, migrator: &Migrator) -> anyhow::Result<()> {
    let applied: Vec<Applied> = sqlx::query_as(
        "SELECT version, description, success, checksum FROM _sqlx_migrations ORDER BY version",
    )
    .fetch_all(&mut *conn)
    .await
    .context("reading its migrations")?;
    let ours: Vec<_> = migrator
        .iter()
        .filter(|m| m.migration_type.is_up_migration())
        .collect();
    if let Some(failed) = applied.iter().find(|a| !a.success) {
        anyhow::bail!(
            "its migration {} ({}) failed part-way; open it with this server once to finish it",
            failed.version,
            failed.description
        );
    }
    let unknown: Vec<String> = applied
        .iter()
        .filter(|a| !ours.iter().any(|m| m.version == a.version))
        .map(|a| format!("{} ({})", a.version, a.description))
        .collect();
    anyhow::ensure!(
        unknown.is_empty(),
        "it is ahead of this server: it has migration {} this server does not know; \
         use the server that wrote it",
        unknown.join(", ")
    );
    let missing: Vec<String> = ours
        .iter()
        .filter(|m| !applied.iter().any(|a| a.version == m.version))
        .map(|m| format!("{} ({})", m.version, m.description))
        .collect();
    anyhow::ensure!(
        missing.is_empty(),
        "it is behind this server: migration {} not applied; start this server once on the \
         file (it applies them), stop it, then migrate",
        missing.join(", ")
    );
    for m in &ours {
        if let Some(a) = applied.iter().find(|a| a.version == m.version) {
            anyhow::ensure!(
                a.checksum == m.checksum.as_ref(),
                "its migration {} ({}) differs from this server's",
                m.version,
                m.description
            );
        }
    }
    Ok(())
}
