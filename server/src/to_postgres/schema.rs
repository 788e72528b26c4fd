//! The tables and columns of each backend as its own catalogue describes them, in one vocabulary,
//! and where the two disagree. The copy is driven by these (no table is named in code), and the
//! e2e suite checks with the same readers that the two migration sets define the same schema.
use std::collections::BTreeMap;
use std::fmt;

use anyhow::Context;
use sqlx::{PgConnection, SqliteConnection};

/// sqlx's own bookkeeping: each database has its own (timestamps and checksums differ by
/// design), written by running that backend's migrations, never copied.
pub const MIGRATIONS_TABLE: &str = "_sqlx_migrations";

/// A column type in the one vocabulary of both migration sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kind {
    /// SQLite's 64-bit INTEGER, PostgreSQL's BIGINT.
    Integer,
    /// DOUBLE PRECISION on both.
    Double,
    Text,
    /// PostgreSQL's BOOLEAN; SQLite declares BOOLEAN and stores 0 and 1.
    Boolean,
    /// SQLite's BLOB, PostgreSQL's BYTEA (no table has one yet; the copy carries them).
    Bytes,
}

impl Kind {
    /// The kind of a declared type (SQLite's `pragma_table_info` type or PostgreSQL's
    /// `information_schema` `data_type`); `None` for a type neither migration set uses.
    pub fn of(sql_type: &str) -> Option<Kind> {
        Some(match sql_type.to_ascii_lowercase().as_str() {
            "integer" | "bigint" => Kind::Integer,
            "double precision" => Kind::Double,
            "text" => Kind::Text,
            "boolean" => Kind::Boolean,
            "blob" | "bytea" => Kind::Bytes,
            _ => return None,
        })
    }
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Kind::Integer => "integer",
            Kind::Double => "double",
            Kind::Text => "text",
            Kind::Boolean => "boolean",
            Kind::Bytes => "bytes",
        })
    }
}

/// Whether a column may hold NULL. Primary-key columns are compared as keys: PostgreSQL makes
/// them NOT NULL, SQLite only where written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Nulls {
    Key,
    NotNull,
    Null,
}

impl Nulls {
    fn of(key: bool, not_null: bool) -> Nulls {
        match (key, not_null) {
            (true, _) => Nulls::Key,
            (false, true) => Nulls::NotNull,
            (false, false) => Nulls::Null,
        }
    }
}

impl fmt::Display for Nulls {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Nulls::Key => "key",
            Nulls::NotNull => "not null",
            Nulls::Null => "null",
        })
    }
}

/// One column.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Column {
    pub name: String,
    pub kind: Kind,
    pub nulls: Nulls,
    /// PostgreSQL fills it from a sequence (an identity or `serial` column): after a copy that
    /// writes its values the sequence must be moved past them.
    pub generated: bool,
}

/// table → its columns in declaration order, `_sqlx_migrations` left out.
pub type Schema = BTreeMap<String, Vec<Column>>;

/// The PostgreSQL name of SQLite's implicit `rowid`: tables whose queries order by insertion
/// (audit entries, catalogue options) have it as an identity column there.
pub const ROWID: &str = "rowid";

/// The schema of a SQLite database.
pub async fn sqlite(conn: &mut SqliteConnection) -> anyhow::Result<Schema> {
    let rows: Vec<(String, String, String, i64, i64)> = sqlx::query_as(
        "SELECT m.name, p.name, p.type, p.\"notnull\", p.pk FROM sqlite_master m, \
         pragma_table_info(m.name) p WHERE m.type = 'table' AND m.name NOT LIKE 'sqlite_%' \
         AND m.name <> '_sqlx_migrations' ORDER BY m.name, p.cid",
    )
    .fetch_all(conn)
    .await
    .context("reading the SQLite schema")?;
    let mut schema = Schema::new();
    for (table, column, ty, not_null, pk) in rows {
        add_column(
            &mut schema,
            table,
            column,
            &ty,
            Nulls::of(pk > 0, not_null != 0),
            false,
        )?;
    }
    Ok(schema)
}

/// Adds a column as one of the readers read it, refusing a type the copy does not know.
fn add_column(
    schema: &mut Schema,
    table: String,
    column: String,
    ty: &str,
    nulls: Nulls,
    generated: bool,
) -> anyhow::Result<()> {
    let kind = Kind::of(ty).with_context(|| {
        format!("column {table}.{column} has type {ty}, which the copy does not know")
    })?;
    schema.entry(table).or_default().push(Column {
        name: column,
        kind,
        nulls,
        generated,
    });
    Ok(())
}

/// The schema of the PostgreSQL database's current schema (`public` unless the URL's
/// `search_path` says otherwise).
pub async fn postgres(conn: &mut PgConnection) -> anyhow::Result<Schema> {
    let rows: Vec<(String, String, String, bool, bool, bool)> = sqlx::query_as(
        "SELECT c.table_name::text, c.column_name::text, c.data_type::text, \
         c.is_nullable = 'NO', \
         EXISTS (SELECT 1 FROM information_schema.key_column_usage k \
           JOIN information_schema.table_constraints t ON t.constraint_name = k.constraint_name \
           AND t.table_schema = k.table_schema AND t.table_name = k.table_name \
           AND t.constraint_type = 'PRIMARY KEY' \
           WHERE k.table_schema = c.table_schema AND k.table_name = c.table_name \
           AND k.column_name = c.column_name), \
         c.is_identity = 'YES' OR COALESCE(c.column_default LIKE 'nextval(%', FALSE) \
         FROM information_schema.columns c JOIN information_schema.tables t \
         ON t.table_schema = c.table_schema AND t.table_name = c.table_name \
         WHERE c.table_schema = current_schema() AND t.table_type = 'BASE TABLE' \
         AND c.table_name <> '_sqlx_migrations' ORDER BY c.table_name, c.ordinal_position",
    )
    .fetch_all(conn)
    .await
    .context("reading the PostgreSQL schema")?;
    let mut schema = Schema::new();
    for (table, column, ty, not_null, key, generated) in rows {
        add_column(
            &mut schema,
            table,
            column,
            &ty,
            Nulls::of(key, not_null),
            generated,
        )?;
    }
    Ok(schema)
}

/// Every way the two schemas disagree, in words (empty: they agree). A PostgreSQL table may
/// have a generated `rowid` SQLite does not list: it is SQLite's implicit one.
pub fn differences(sqlite: &Schema, postgres: &Schema) -> Vec<String> {
    let mut found = Vec::new();
    for table in sqlite.keys().filter(|t| !postgres.contains_key(*t)) {
        found.push(format!("table {table} is only in SQLite"));
    }
    for table in postgres.keys().filter(|t| !sqlite.contains_key(*t)) {
        found.push(format!("table {table} is only in PostgreSQL"));
    }
    for (table, lite) in sqlite {
        let Some(pg) = postgres.get(table) else {
            continue;
        };
        for c in lite {
            match pg.iter().find(|p| p.name == c.name) {
                None => found.push(format!("column {table}.{} is only in SQLite", c.name)),
                Some(p) if (p.kind, p.nulls) != (c.kind, c.nulls) => found.push(format!(
                    "column {table}.{} is {} {} in SQLite but {} {} in PostgreSQL",
                    c.name, c.kind, c.nulls, p.kind, p.nulls
                )),
                Some(_) => {}
            }
        }
        for p in pg.iter().filter(|p| !lite.iter().any(|c| c.name == p.name)) {
            if !(p.name == ROWID && p.generated) {
                found.push(format!("column {table}.{} is only in PostgreSQL", p.name));
            }
        }
    }
    found
}

/// Whether PostgreSQL's `table` has SQLite's implicit rowid as a column of its own.
pub fn has_rowid(postgres: &Schema, sqlite: &Schema, table: &str) -> bool {
    let listed = |s: &Schema| {
        s.get(table)
            .is_some_and(|cs| cs.iter().any(|c| c.name == ROWID))
    };
    listed(postgres) && !listed(sqlite)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn column(name: &str, kind: Kind, nulls: Nulls) -> Column {
        Column {
            name: name.into(),
            kind,
            nulls,
            generated: false,
        }
    }

    fn one(table: &str, columns: Vec<Column>) -> Schema {
        Schema::from([(table.to_owned(), columns)])
    }

    #[test]
    fn agreeing_schemas_have_no_differences_and_a_generated_rowid_is_sqlites_own() {
        let lite = one("audit_log", vec![column("id", Kind::Text, Nulls::Key)]);
        let mut rowid = column(ROWID, Kind::Integer, Nulls::NotNull);
        rowid.generated = true;
        let pg = one(
            "audit_log",
            vec![column("id", Kind::Text, Nulls::Key), rowid],
        );
        assert_eq!(differences(&lite, &pg), Vec::<String>::new());
        assert!(has_rowid(&pg, &lite, "audit_log"));
        assert!(!has_rowid(&lite, &lite, "audit_log"));
    }

    #[test]
    fn each_disagreement_is_named() {
        let lite = Schema::from([
            (
                "a".to_owned(),
                vec![column("x", Kind::Boolean, Nulls::NotNull)],
            ),
            ("only_lite".to_owned(), vec![]),
        ]);
        let pg = Schema::from([
            (
                "a".to_owned(),
                vec![
                    column("x", Kind::Integer, Nulls::NotNull),
                    // Not generated: a real column SQLite lacks, not its rowid.
                    column(ROWID, Kind::Integer, Nulls::NotNull),
                ],
            ),
            ("only_pg".to_owned(), vec![]),
        ]);
        assert_eq!(
            differences(&lite, &pg),
            [
                "table only_lite is only in SQLite",
                "table only_pg is only in PostgreSQL",
                "column a.x is boolean not null in SQLite but integer not null in PostgreSQL",
                "column a.rowid is only in PostgreSQL",
            ]
        );
    }

    #[test]
    fn the_declared_types_of_both_sets_have_kinds_and_others_none() {
        assert_eq!(Kind::of("INTEGER"), Some(Kind::Integer));
        assert_eq!(Kind::of("bigint"), Some(Kind::Integer));
        assert_eq!(Kind::of("DOUBLE PRECISION"), Some(Kind::Double));
        assert_eq!(Kind::of("BOOLEAN"), Some(Kind::Boolean));
        assert_eq!(Kind::of("bytea"), Some(Kind::Bytes));
        assert_eq!(Kind::of("REAL"), None);
        assert_eq!(Kind::of("timestamp with time zone"), None);
    }
}
