//! The PostgreSQL database a clinic moves into: brought to this binary's migrations, and taken
//! only while it holds nothing but what those migrations wrote (a copy into a used database
//! would be a half-merge of two clinics). Inside the copy's transaction its tables are locked
//! against other writers, and afterwards its sequences are moved past the copied values.
use anyhow::Context;
use sqlx::{Connection, PgConnection};

use super::copy::quoted;
use super::schema::Schema;
use crate::db::{Backend, Location, migrator};

/// Rows the migrations themselves write (0002's built-in catalogue and advice sets): a table
/// holding only rows that match its condition here is as fresh as an empty one. A migration
/// that seeds another table must add it here, or every copy is refused naming that table.
const SEEDED_BY_MIGRATIONS: &[(&str, &str)] = &[
    ("catalogue_options", "builtin"),
    ("advice_sets", "builtin"),
    (
        "advice_set_groups",
        "advice_set IN (SELECT key FROM advice_sets WHERE builtin)",
    ),
];

/// Connects to `to` and applies this binary's PostgreSQL migrations.
pub async fn open(to: &Location) -> anyhow::Result<PgConnection> {
    let Location::Postgres(url) = to else {
        anyhow::bail!("--to names {to}, not a postgres:// URL");
    };
    // sqlx's errors quote no URL; ours name the one without its password.
    let mut conn = PgConnection::connect(url)
        .await
        .with_context(|| format!("connecting to {to}"))?;
    migrator(Backend::Postgres)
        .run(&mut conn)
        .await
        .with_context(|| format!("applying the PostgreSQL migrations to {to}"))?;
    Ok(conn)
}

/// Locks every table against writes by others until the transaction ends (reads go on): what
/// is found empty stays empty, and nothing lands beside the copy.
pub async fn lock(conn: &mut PgConnection, tables: &[String]) -> anyhow::Result<()> {
    let names: Vec<String> = tables.iter().map(|t| quoted(t)).collect();
    sqlx::query(sqlx::AssertSqlSafe(format!(
        "LOCK TABLE {} IN EXCLUSIVE MODE",
        names.join(", ")
    )))
    .execute(conn)
    .await
    .context("locking the PostgreSQL tables")?;
    Ok(())
}

/// The tables holding rows the migrations did not write, in `tables`' order.
pub async fn tables_with_data(
    conn: &mut PgConnection,
    tables: &[String],
) -> anyhow::Result<Vec<String>> {
    let mut found = Vec::new();
    for table in tables {
        let seeded = SEEDED_BY_MIGRATIONS
            .iter()
            .find(|(t, _)| t == table)
            .map(|(_, condition)| *condition);
        let sql = match seeded {
            Some(condition) => format!(
                "SELECT EXISTS (SELECT 1 FROM {} WHERE NOT ({condition}))",
                quoted(table)
            ),
            None => format!("SELECT EXISTS (SELECT 1 FROM {})", quoted(table)),
        };
        let has: bool = sqlx::query_scalar(sqlx::AssertSqlSafe(sql))
            .fetch_one(&mut *conn)
            .await
            .with_context(|| format!("reading table {table}"))?;
        if has {
            found.push(table.clone());
        }
    }
    Ok(found)
}

/// Empties `tables` (in reverse, so each goes before the tables it references): the rows the
/// migrations seeded give way to the clinic's own, which were seeded by the same migrations
/// and then lived on (a built-in option retired, say).
pub async fn clear(conn: &mut PgConnection, tables: &[String]) -> anyhow::Result<()> {
    for table in tables.iter().rev() {
        sqlx::query(sqlx::AssertSqlSafe(format!(
            "DELETE FROM {}",
            quoted(table)
        )))
        .execute(&mut *conn)
        .await
        .with_context(|| format!("emptying table {table}"))?;
    }
    Ok(())
}

/// Moves the sequence of every generated column past its largest value, so the next row the
/// server inserts continues the copied order instead of restarting at 1.
pub async fn advance_sequences(conn: &mut PgConnection, schema: &Schema) -> anyhow::Result<()> {
    for (table, columns) in schema {
        for column in columns.iter().filter(|c| c.generated) {
            sqlx::query(sqlx::AssertSqlSafe(format!(
                "SELECT setval(pg_get_serial_sequence($1, $2), \
                 COALESCE((SELECT MAX({}) FROM {}), 0) + 1, false)",
                quoted(&column.name),
                quoted(table)
            )))
            .bind(quoted(table))
            .bind(&column.name)
            .execute(&mut *conn)
            .await
            .with_context(|| format!("moving the sequence of {table}.{}", column.name))?;
        }
    }
    Ok(())
}
