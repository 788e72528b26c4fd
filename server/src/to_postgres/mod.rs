//! `server migrate-to-postgres --from FILE.db --to postgres://…`: moves a clinic from its
//! SQLite file into an empty PostgreSQL database.
//!
//! The file is opened read-only and must be a RobOTA database at exactly this binary's
//! migrations ([`source`]); the target gets this binary's PostgreSQL migrations and must hold
//! nothing else ([`target`]). The tables and columns come from the two databases' catalogues,
//! which must agree ([`schema`]); nothing here names a table. Every table is then copied in one
//! PostgreSQL transaction, in foreign-key order ([`order`]), in batches ([`copy`]), all read from
//! one SQLite read transaction, so the copy is one consistent moment of the file even if a
//! server still writes to it. Before the commit each table's rows are counted on both sides;
//! any difference rolls everything back.
//!
//! sqlx's `_sqlx_migrations` is not copied: the target has its own from running its migrations.
mod copy;
mod order;
pub mod schema;
mod source;
mod target;

use std::fmt;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use sqlx::{Connection, PgConnection, SqliteConnection};

use crate::db::{Backend, Location, migrator};
use copy::TablePlan;
use schema::Nulls;

/// What a finished copy moved: per table, the rows in SQLite and in PostgreSQL (equal, or the
/// copy would have been rolled back).
#[derive(Debug, Clone)]
pub struct Report {
    pub tables: Vec<TableCount>,
    /// The copy itself (from the first row read to the counts), and all of it (opening both
    /// databases and migrating the target too).
    pub copying: Duration,
    pub elapsed: Duration,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TableCount {
    pub table: String,
    pub sqlite: i64,
    pub postgres: i64,
}

impl Report {
    pub fn rows(&self) -> i64 {
        self.tables.iter().map(|t| t.postgres).sum()
    }
}

/// Copies the clinic in `from` into `to`, or changes nothing in `to` and says why not.
pub async fn migrate(from: &Path, to: &Location) -> anyhow::Result<Report> {
    let started = Instant::now();
    // The source first: a wrong file leaves the target untouched, not even migrated.
    let mut lite = source::open(from, migrator(Backend::Sqlite)).await?;
    let mut snapshot = lite.begin().await?;
    let lite_schema = schema::sqlite(&mut snapshot).await?;
    let mut pg = target::open(to).await?;
    let pg_schema = schema::postgres(&mut pg).await?;
    let differences = schema::differences(&lite_schema, &pg_schema);
    anyhow::ensure!(
        differences.is_empty(),
        "the SQLite and PostgreSQL schemas of this server disagree: {}",
        differences.join("; ")
    );
    let references = order::references(&mut pg).await?;
    let tables = order::fill_order(lite_schema.keys().map(String::as_str), &references)?;
    let plans: Vec<TablePlan> = tables
        .iter()
        .map(|t| plan(t, &lite_schema, &pg_schema))
        .collect();

    let mut tx = pg.begin().await?;
    target::lock(&mut tx, &tables).await?;
    let used = target::tables_with_data(&mut tx, &tables).await?;
    if !used.is_empty() {
        let named: Vec<String> = used.iter().map(|t| format!("`{t}`")).collect();
        anyhow::bail!(
            "{to} already holds clinic data (not empty: table {}); migrate into a new, empty \
             database (nothing was copied)",
            named.join(", ")
        );
    }
    target::clear(&mut tx, &tables).await?;
    let copy_started = Instant::now();
    let mut counts = Vec::with_capacity(plans.len());
    for plan in &plans {
        let copied = copy::copy_table(&mut snapshot, &mut tx, plan)
            .await
            .with_context(|| format!("copying table {} (nothing was copied)", plan.name))?;
        tracing::info!(table = %plan.name, rows = copied, "copied");
        counts.push(TableCount {
            table: plan.name.clone(),
            sqlite: count_sqlite(&mut snapshot, &plan.name).await?,
            postgres: count_postgres(&mut tx, &plan.name).await?,
        });
    }
    let report = Report {
        tables: counts,
        copying: copy_started.elapsed(),
        elapsed: started.elapsed(),
    };
    let wrong: Vec<&TableCount> = report
        .tables
        .iter()
        .filter(|c| c.sqlite != c.postgres)
        .collect();
    if !wrong.is_empty() {
        tx.rollback().await?;
        anyhow::bail!(
            "row counts differ in {}; rolled back, nothing was copied\n{report}",
            wrong
                .iter()
                .map(|c| c.table.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    target::advance_sequences(&mut tx, &pg_schema).await?;
    tx.commit()
        .await
        .with_context(|| format!("committing the copy to {to}"))?;
    snapshot.rollback().await.ok();
    Ok(Report {
        elapsed: started.elapsed(),
        ..report
    })
}

/// What to copy of `table`: the SQLite columns, and SQLite's rowid where PostgreSQL keeps it.
fn plan(table: &str, lite: &schema::Schema, pg: &schema::Schema) -> TablePlan {
    let mut columns: Vec<(String, schema::Kind)> = lite[table]
        .iter()
        .map(|c| (c.name.clone(), c.kind))
        .collect();
    if schema::has_rowid(pg, lite, table) {
        columns.push((schema::ROWID.to_owned(), schema::Kind::Integer));
    }
    let key = lite[table]
        .iter()
        .enumerate()
        .filter(|(_, c)| c.nulls == Nulls::Key)
        .map(|(i, _)| i)
        .collect();
    let overrides_generated = pg[table]
        .iter()
        .any(|c| c.generated && columns.iter().any(|(n, _)| *n == c.name));
    TablePlan {
        name: table.to_owned(),
        columns,
        key,
        overrides_generated,
    }
}

/// Rows in `table` of the SQLite snapshot.
async fn count_sqlite(conn: &mut SqliteConnection, table: &str) -> anyhow::Result<i64> {
    let sql = format!("SELECT COUNT(*) FROM {}", copy::quoted(table));
    sqlx::query_scalar(sqlx::AssertSqlSafe(sql))
        .fetch_one(conn)
        .await
        .with_context(|| format!("counting the rows of {table} in SQLite"))
}

/// Rows in `table` as the copy's PostgreSQL transaction sees it.
async fn count_postgres(conn: &mut PgConnection, table: &str) -> anyhow::Result<i64> {
    let sql = format!("SELECT COUNT(*) FROM {}", copy::quoted(table));
    sqlx::query_scalar(sqlx::AssertSqlSafe(sql))
        .fetch_one(conn)
        .await
        .with_context(|| format!("counting the rows of {table} in PostgreSQL"))
}

impl fmt::Display for Report {
    /// The table of counts, then the total and the rate.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let width = self
            .tables
            .iter()
            .map(|t| t.table.len())
            .chain(["table".len()])
            .max()
            .unwrap_or(5);
        writeln!(
            f,
            "{:<width$}  {:>10}  {:>10}",
            "table", "SQLite", "PostgreSQL"
        )?;
        for t in &self.tables {
            let mark = if t.sqlite == t.postgres {
                ""
            } else {
                "  differs"
            };
            writeln!(
                f,
                "{:<width$}  {:>10}  {:>10}{mark}",
                t.table, t.sqlite, t.postgres
            )?;
        }
        let copying = self.copying.as_secs_f64();
        write!(
            f,
            "{} rows in {} tables copied in {copying:.2} s ({:.0} rows/s); {:.2} s in all",
            self.rows(),
            self.tables.len(),
            self.rows() as f64 / copying.max(1e-9),
            self.elapsed.as_secs_f64()
        )
    }
}
