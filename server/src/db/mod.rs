//! The embedded SQLite database: opening it, migrations, and one module of SQL per entity.
//!
//! Every query is a free async function over `&mut SqliteConnection`; the caller (a handler)
//! owns the transaction. Queries are checked at run time (`query_as` + `FromRow`) so a clean
//! clone builds without a database or offline query data.
use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use anyhow::Context;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{SqliteConnection, SqlitePool};
use time::OffsetDateTime;

pub mod advice_sets;
pub mod audit;
pub mod catalogue;
pub mod drift;
pub mod goals;
pub mod jobs;
pub mod models;
pub mod patients;
pub mod plans;
pub mod robots;
pub mod sessions;
pub mod stats;
pub mod submissions;
pub mod tokens;
pub mod users;
pub mod web_sessions;

/// Opens (creating if missing) the database file and applies the embedded migrations.
///
/// Health data is readable by its owner only: a directory created here is 0700, and the database
/// file is created (or tightened to) 0600 before SQLite opens it; SQLite gives the WAL and SHM
/// files the database file's mode, and existing ones are tightened too.
pub async fn connect(path: &Path) -> anyhow::Result<SqlitePool> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        private_dir(dir)
            .with_context(|| format!("creating database directory {}", dir.display()))?;
    }
    private_files(path).with_context(|| format!("protecting database file {}", path.display()))?;
    let options = SqliteConnectOptions::from_str("sqlite://")?
        .filename(path)
        .create_if_missing(true)
        .journal_mode(SqliteJournalMode::Wal)
        .synchronous(SqliteSynchronous::Normal)
        .foreign_keys(true)
        .busy_timeout(Duration::from_secs(5));
    let pool = SqlitePoolOptions::new()
        .max_connections(8)
        .connect_with(options)
        .await
        .with_context(|| format!("opening database {}", path.display()))?;
    sqlx::migrate!("../migrations")
        .run(&pool)
        .await
        .context("applying migrations")?;
    Ok(pool)
}

/// Creates `dir` and its missing parents, owner-only (0700).
fn private_dir(dir: &Path) -> std::io::Result<()> {
    let mut builder = std::fs::DirBuilder::new();
    builder.recursive(true);
    #[cfg(unix)]
    std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
    builder.create(dir)
}

/// Creates `path` empty and owner-only (0600) if missing, else makes it owner-only.
fn private_file(path: &Path) -> std::io::Result<()> {
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(false);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o600);
    drop(options.open(path)?);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))?;
    }
    Ok(())
}

/// The database file and, where they exist, its `-wal` and `-shm` files, owner-only.
fn private_files(db: &Path) -> std::io::Result<()> {
    private_file(db)?;
    for suffix in ["-wal", "-shm"] {
        let mut name = db.as_os_str().to_owned();
        name.push(suffix);
        let side = Path::new(&name);
        if side.exists() {
            private_file(side)?;
        }
    }
    Ok(())
}

/// Begins a transaction that will write. SQLite's default (deferred) transaction reads a
/// snapshot and fails at once with `SQLITE_BUSY_SNAPSHOT` ("database is locked", 517) when it
/// later tries to write after another connection committed; `BEGIN IMMEDIATE` takes the write
/// lock up front, so concurrent writers wait (busy timeout) instead of failing.
pub async fn begin_write(
    pool: &SqlitePool,
) -> sqlx::Result<sqlx::Transaction<'static, sqlx::Sqlite>> {
    pool.begin_with("BEGIN IMMEDIATE").await
}

/// Writes a consistent copy of the database to `dest` (which must not exist).
pub async fn backup(conn: &mut SqliteConnection, dest: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(!dest.exists(), "{} already exists", dest.display());
    // VACUUM INTO accepts an empty file; creating it first gives the copy the owner-only mode.
    private_file(dest).with_context(|| format!("creating {}", dest.display()))?;
    let dest = dest.to_str().context("backup path is not UTF-8")?;
    sqlx::query("VACUUM INTO ?")
        .bind(dest)
        .execute(conn)
        .await
        .context("VACUUM INTO")?;
    Ok(())
}

/// Now, as stored.
pub fn now() -> crate::domain::Timestamp {
    crate::domain::Timestamp::now()
}

/// A time as stored ([`crate::domain::Timestamp::stored`]: fixed-width RFC 3339 in UTC).
pub fn timestamp(t: OffsetDateTime) -> String {
    crate::domain::Timestamp(t).stored()
}

/// A fresh random id, for rows whose id no caller names (audit entries, web sessions).
pub fn new_id() -> String {
    uuid::Uuid::new_v4().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use time::format_description::well_known::Rfc3339;

    #[test]
    fn stored_times_have_one_width_so_text_order_is_time_order() {
        let a = OffsetDateTime::parse("2026-12-15T10:00:00Z", &Rfc3339).unwrap();
        let b = a + time::Duration::milliseconds(500);
        let (ta, tb) = (timestamp(a), timestamp(b));
        assert_eq!(ta.len(), tb.len());
        assert!(ta < tb, "{ta} < {tb}");
        assert_eq!(crate::domain::Timestamp::parse(&tb).unwrap().0, b);
    }

    #[test]
    fn a_time_outside_four_digit_years_is_stored_without_panicking() {
        let early = OffsetDateTime::parse("0000-01-01T00:00:00Z", &Rfc3339).unwrap()
            - time::Duration::days(400);
        assert_eq!(timestamp(early), "0000-01-01T00:00:00.000000000Z");
        let latest = crate::domain::timestamp::STORABLE.1;
        assert_eq!(timestamp(latest).len(), timestamp(early).len());
    }
}
