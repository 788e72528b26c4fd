//! Opening the database named by `--db`: a SQLite file or a PostgreSQL URL, with its migrations,
//! and the few statements whose SQL differs between the two (write transactions, backups).
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Duration;

use anyhow::Context;
use sqlx::ConnectOptions;
use sqlx::any::{AnyConnectOptions, AnyPoolOptions};
use sqlx::migrate::Migrator;
use sqlx::sqlite::SqliteConnectOptions;

use sqlx::{Any, AnyConnection, AnyPool, Transaction};

/// Where the data lives, as `--db` names it.
#[derive(Clone, PartialEq, Eq)]
pub enum Location {
    /// An embedded SQLite file (created with its directory when missing).
    Sqlite(PathBuf),
    /// A PostgreSQL server: `postgres://user:password@host:port/database`.
    Postgres(String),
}

impl FromStr for Location {
    type Err = String;

    /// A `postgres://` or `postgresql://` URL names a PostgreSQL database; anything else is a
    /// SQLite file path (so every path that worked before still does). A URL is checked when
    /// connecting, not here: clap quotes a value its parser refuses in full, password included.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.starts_with("postgres://") || s.starts_with("postgresql://") {
            Ok(Location::Postgres(s.to_owned()))
        } else if s.is_empty() {
            Err("empty database path".into())
        } else {
            Ok(Location::Sqlite(PathBuf::from(s)))
        }
    }
}

impl Location {
    /// Whether a PostgreSQL URL parses; the error names what is wrong, never the URL (it may
    /// hold the password).
    pub fn check(&self) -> Result<(), String> {
        match self {
            Location::Postgres(url) => url_without_secret(url)
                .map(|_| ())
                .map_err(|e| format!("invalid PostgreSQL URL: {e}")),
            Location::Sqlite(_) => Ok(()),
        }
    }

    /// The value to hand another process as `--db` (the password included): for passing on,
    /// never for printing (that is `Display`, which hides it).
    pub fn to_arg(&self) -> std::ffi::OsString {
        match self {
            Location::Sqlite(path) => path.clone().into_os_string(),
            Location::Postgres(url) => url.into(),
        }
    }
}

/// The URL with its password replaced, for logs and errors: the password is never printed.
fn url_without_secret(s: &str) -> Result<String, String> {
    let mut url = url::Url::parse(s).map_err(|e| e.to_string())?;
    if url.password().is_some() {
        let _ = url.set_password(Some("****"));
    }
    // A password may also come as a query parameter.
    let pairs: Vec<(String, String)> = url
        .query_pairs()
        .map(|(k, v)| {
            let v = if k.eq_ignore_ascii_case("password") {
                "****".into()
            } else {
                v.into_owned()
            };
            (k.into_owned(), v)
        })
        .collect();
    if !pairs.is_empty() {
        url.query_pairs_mut().clear().extend_pairs(pairs);
    }
    Ok(url.to_string())
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Sqlite(path) => write!(f, "{}", path.display()),
            Location::Postgres(url) => f.write_str(
                &url_without_secret(url).unwrap_or_else(|_| "postgres://(invalid URL)".into()),
            ),
        }
    }
}

// Debug too goes to logs (clap's parsed config, `{:?}` of settings): the same redacted text.
impl fmt::Debug for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Location({self})")
    }
}

impl From<PathBuf> for Location {
    fn from(path: PathBuf) -> Self {
        Location::Sqlite(path)
    }
}

impl From<&Path> for Location {
    fn from(path: &Path) -> Self {
        Location::Sqlite(path.to_owned())
    }
}

impl From<&PathBuf> for Location {
    fn from(path: &PathBuf) -> Self {
        Location::Sqlite(path.clone())
    }
}

impl From<&Location> for Location {
    fn from(location: &Location) -> Self {
        location.clone()
    }
}

/// Which backend a pool talks to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    Sqlite,
    Postgres,
}

/// The backend behind `pool`.
pub fn backend(pool: &AnyPool) -> Backend {
    match pool.connect_options().database_url.scheme() {
        "sqlite" => Backend::Sqlite,
        _ => Backend::Postgres,
    }
}

/// The migrations embedded in this binary for `backend` (`migrations/`, `migrations/postgres/`).
pub fn migrator(backend: Backend) -> &'static Migrator {
    static SQLITE: Migrator = sqlx::migrate!("../migrations");
    static POSTGRES: Migrator = sqlx::migrate!("../migrations/postgres");
    match backend {
        Backend::Sqlite => &SQLITE,
        Backend::Postgres => &POSTGRES,
    }
}

/// Opens the database, creating a SQLite file if missing, and applies the embedded migrations.
pub async fn connect(location: impl Into<Location>) -> anyhow::Result<AnyPool> {
    sqlx::any::install_default_drivers();
    let location = location.into();
    match &location {
        Location::Sqlite(path) => connect_sqlite(path).await,
        Location::Postgres(url) => connect_postgres(url, &location).await,
    }
}

async fn connect_postgres(url: &str, shown: &Location) -> anyhow::Result<AnyPool> {
    shown.check().map_err(anyhow::Error::msg)?;
    // sqlx's own errors quote no URL; ours name the redacted one.
    let pool = AnyPoolOptions::new()
        .max_connections(8)
        .acquire_timeout(Duration::from_secs(10))
        .connect(url)
        .await
        .with_context(|| format!("connecting to {shown}"))?;
    migrator(Backend::Postgres)
        .run(&pool)
        .await
        .context("applying migrations")?;
    Ok(pool)
}

/// Opens (creating if missing) the database file and applies the embedded migrations.
///
/// Health data is readable by its owner only: a directory created here is 0700, and the database
/// file is created (or tightened to) 0600 before SQLite opens it; SQLite gives the WAL and SHM
/// files the database file's mode, and existing ones are tightened too.
async fn connect_sqlite(path: &Path) -> anyhow::Result<AnyPool> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        private_dir(dir)
            .with_context(|| format!("creating database directory {}", dir.display()))?;
    }
    private_files(path).with_context(|| format!("protecting database file {}", path.display()))?;
    // `Any` opens SQLite from a URL, which carries the file and the create flag but not the
    // pragmas: those are set on every new connection instead (WAL persists in the file; the
    // others are per connection).
    let url = SqliteConnectOptions::from_str("sqlite://")?
        .filename(path)
        .create_if_missing(true)
        .to_url_lossy();
    let options = AnyConnectOptions::from_url(&url)?;
    let pool = AnyPoolOptions::new()
        .max_connections(8)
        .after_connect(|conn, _| {
            Box::pin(async move {
                sqlx::raw_sql(
                    "PRAGMA journal_mode = WAL; PRAGMA synchronous = NORMAL; \
                     PRAGMA foreign_keys = ON; PRAGMA busy_timeout = 5000;",
                )
                .execute(conn)
                .await
                .map(drop)
            })
        })
        .connect_with(options)
        .await
        .with_context(|| format!("opening database {}", path.display()))?;
    migrator(Backend::Sqlite)
        .run(&pool)
        .await
        .context("applying migrations")?;
    Ok(pool)
}

/// Creates `dir` and its missing parents, owner-only (0700).
pub(crate) fn private_dir(dir: &Path) -> std::io::Result<()> {
    let mut builder = std::fs::DirBuilder::new();
    builder.recursive(true);
    #[cfg(unix)]
    std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
    builder.create(dir)
}

/// Creates `path` empty and owner-only (0600) if missing, else makes it owner-only.
pub(crate) fn private_file(path: &Path) -> std::io::Result<()> {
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
///
/// PostgreSQL gets the same rule, so the code above it keeps its guarantees (a check and the
/// write it decides are not interleaved with another writer's, on any replica): a plain
/// transaction that first takes one transaction-scoped advisory lock, released at commit or
/// rollback. Finer locks (per patient) are a later step.
pub async fn begin_write(pool: &AnyPool) -> sqlx::Result<Transaction<'static, Any>> {
    match backend(pool) {
        Backend::Sqlite => pool.begin_with("BEGIN IMMEDIATE").await,
        Backend::Postgres => {
            let mut tx = pool.begin().await?;
            sqlx::query("SELECT pg_advisory_xact_lock($1)")
                .bind(WRITE_LOCK)
                .execute(&mut *tx)
                .await?;
            Ok(tx)
        }
    }
}

/// The advisory lock key every PostgreSQL write transaction holds ("RobOTA w" in ASCII).
const WRITE_LOCK: i64 = 0x526f_624f_5441_2077;

/// Writes a consistent copy of the database to `dest` (which must not exist).
/// SQLite only: a PostgreSQL database is copied with its own tools (`pg_dump`).
pub async fn backup(conn: &mut AnyConnection, dest: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(
        conn.backend_name().eq_ignore_ascii_case("sqlite"),
        "backup copies a SQLite database; for PostgreSQL use pg_dump"
    );
    anyhow::ensure!(!dest.exists(), "{} already exists", dest.display());
    // VACUUM INTO accepts an empty file; creating it first gives the copy the owner-only mode.
    private_file(dest).with_context(|| format!("creating {}", dest.display()))?;
    let dest = dest.to_str().context("backup path is not UTF-8")?;
    sqlx::query("VACUUM INTO $1")
        .bind(dest)
        .execute(conn)
        .await
        .context("VACUUM INTO")?;
    Ok(())
}
