//! Copying one table: rows are read from SQLite as a stream and written to PostgreSQL in
//! batches, one `INSERT … SELECT * FROM UNNEST($1, $2, …)` per batch with one array per column,
//! so a table of 100k rows is some tens of round trips and one prepared statement, and memory
//! holds one batch at a time (bounded in rows and in bytes: a model version's JSON can be large).
//!
//! Each value is checked against the PostgreSQL column as it is read, since SQLite stores any
//! value in any column: SQLite's 0/1 becomes a BOOLEAN, an INTEGER in a DOUBLE PRECISION column a
//! double, and what PostgreSQL would refuse or change (a NUL in text, a 2 in a boolean, text in an
//! integer column) fails the copy naming the table, column and row.
use futures_util::TryStreamExt;
use sqlx::sqlite::{SqliteRow, SqliteValueRef};
use sqlx::{Decode, PgConnection, Row, Sqlite, SqliteConnection, TypeInfo, ValueRef};

use super::schema::Kind;

/// Rows per batch, and the bytes of text and blobs after which a batch is sent early.
const BATCH_ROWS: usize = 2_000;
const BATCH_BYTES: usize = 4 << 20;

/// What to copy of a table.
#[derive(Debug, Clone)]
pub struct TablePlan {
    pub name: String,
    /// Columns as named on both sides, with their kind; SQLite's implicit `rowid` included where
    /// PostgreSQL has it as a column.
    pub columns: Vec<(String, Kind)>,
    /// Positions in `columns` of the primary key, to name a row that cannot be copied.
    pub key: Vec<usize>,
    /// A column PostgreSQL generates is written: the insert must override it.
    pub overrides_generated: bool,
}

/// Copies every row of `plan`'s table from `source` into `target`; returns the rows written.
pub async fn copy_table(
    source: &mut SqliteConnection,
    target: &mut PgConnection,
    plan: &TablePlan,
) -> anyhow::Result<u64> {
    let names: Vec<String> = plan.columns.iter().map(|(n, _)| quoted(n)).collect();
    let select = format!("SELECT {} FROM {}", names.join(", "), quoted(&plan.name));
    let arrays: Vec<String> = plan
        .columns
        .iter()
        .enumerate()
        .map(|(i, (_, kind))| format!("${}::{}", i + 1, array_type(*kind)))
        .collect();
    let insert = format!(
        "INSERT INTO {} ({}){} SELECT * FROM UNNEST({})",
        quoted(&plan.name),
        names.join(", "),
        if plan.overrides_generated {
            " OVERRIDING SYSTEM VALUE"
        } else {
            ""
        },
        arrays.join(", ")
    );
    let mut batch = Batch::new(plan);
    let mut written = 0;
    let mut rows = sqlx::query(sqlx::AssertSqlSafe(select)).fetch(source);
    while let Some(row) = rows.try_next().await? {
        batch
            .push(&row)
            .map_err(|e| anyhow::anyhow!("{}: {e}", row_name(plan, &row)))?;
        if batch.rows >= BATCH_ROWS || batch.bytes >= BATCH_BYTES {
            written += batch.send(target, &insert).await?;
        }
    }
    if batch.rows > 0 {
        written += batch.send(target, &insert).await?;
    }
    Ok(written)
}

/// One batch: a column of values per column of the table.
struct Batch {
    columns: Vec<(String, Values)>,
    rows: usize,
    bytes: usize,
}

/// The values of one column, as the array PostgreSQL unnests.
enum Values {
    Integer(Vec<Option<i64>>),
    Double(Vec<Option<f64>>),
    Text(Vec<Option<String>>),
    Boolean(Vec<Option<bool>>),
    Bytes(Vec<Option<Vec<u8>>>),
}

impl Values {
    fn new(kind: Kind) -> Values {
        match kind {
            Kind::Integer => Values::Integer(Vec::new()),
            Kind::Double => Values::Double(Vec::new()),
            Kind::Text => Values::Text(Vec::new()),
            Kind::Boolean => Values::Boolean(Vec::new()),
            Kind::Bytes => Values::Bytes(Vec::new()),
        }
    }

    fn empty_like(&self) -> Values {
        Values::new(match self {
            Values::Integer(_) => Kind::Integer,
            Values::Double(_) => Kind::Double,
            Values::Text(_) => Kind::Text,
            Values::Boolean(_) => Kind::Boolean,
            Values::Bytes(_) => Kind::Bytes,
        })
    }

    /// Appends one SQLite value; returns the bytes it holds (text and blobs), or why it cannot
    /// go into this column.
    fn push(&mut self, value: SqliteValueRef<'_>) -> Result<usize, String> {
        if value.is_null() {
            match self {
                Values::Integer(v) => v.push(None),
                Values::Double(v) => v.push(None),
                Values::Text(v) => v.push(None),
                Values::Boolean(v) => v.push(None),
                Values::Bytes(v) => v.push(None),
            }
            return Ok(0);
        }
        // The stored value's own type (SQLite's storage class), not the column's declared one.
        let stored = value.type_info().name().to_owned();
        let wrong = |wanted: &str| format!("holds a {stored} value where {wanted} belongs");
        let decode_err = |e: sqlx::error::BoxDynError| e.to_string();
        match self {
            Values::Integer(v) => {
                if stored != "INTEGER" {
                    return Err(wrong("an integer"));
                }
                v.push(Some(
                    <i64 as Decode<Sqlite>>::decode(value).map_err(decode_err)?,
                ));
                Ok(0)
            }
            Values::Double(v) => {
                // A REAL-affinity column may keep an integral double as an integer.
                if stored != "REAL" && stored != "INTEGER" {
                    return Err(wrong("a double"));
                }
                v.push(Some(
                    <f64 as Decode<Sqlite>>::decode(value).map_err(decode_err)?,
                ));
                Ok(0)
            }
            Values::Boolean(v) => {
                if stored != "INTEGER" {
                    return Err(wrong("a boolean (0 or 1)"));
                }
                match <i64 as Decode<Sqlite>>::decode(value).map_err(decode_err)? {
                    0 => v.push(Some(false)),
                    1 => v.push(Some(true)),
                    other => return Err(format!("holds {other} where a boolean (0 or 1) belongs")),
                }
                Ok(0)
            }
            Values::Text(v) => {
                if stored != "TEXT" {
                    return Err(wrong("text"));
                }
                let text = <String as Decode<Sqlite>>::decode(value)
                    .map_err(|e| format!("holds text that is not UTF-8 ({e})"))?;
                if text.contains('\0') {
                    return Err("holds a NUL byte, which PostgreSQL text cannot hold".into());
                }
                let len = text.len();
                v.push(Some(text));
                Ok(len)
            }
            Values::Bytes(v) => {
                if stored != "BLOB" {
                    return Err(wrong("bytes"));
                }
                let bytes = <Vec<u8> as Decode<Sqlite>>::decode(value).map_err(decode_err)?;
                let len = bytes.len();
                v.push(Some(bytes));
                Ok(len)
            }
        }
    }
}

impl Batch {
    fn new(plan: &TablePlan) -> Batch {
        Batch {
            columns: plan
                .columns
                .iter()
                .map(|(name, kind)| (name.clone(), Values::new(*kind)))
                .collect(),
            rows: 0,
            bytes: 0,
        }
    }

    fn push(&mut self, row: &SqliteRow) -> Result<(), String> {
        for (i, (name, values)) in self.columns.iter_mut().enumerate() {
            let raw = row.try_get_raw(i).map_err(|e| e.to_string())?;
            self.bytes += values.push(raw).map_err(|e| format!("column {name} {e}"))?;
        }
        self.rows += 1;
        Ok(())
    }

    /// Inserts the batch and empties it; returns the rows PostgreSQL inserted.
    async fn send(&mut self, target: &mut PgConnection, insert: &str) -> anyhow::Result<u64> {
        let mut query = sqlx::query(sqlx::AssertSqlSafe(insert.to_owned()));
        for (_, values) in &mut self.columns {
            let taken = std::mem::replace(values, values.empty_like());
            query = match taken {
                Values::Integer(v) => query.bind(v),
                Values::Double(v) => query.bind(v),
                Values::Text(v) => query.bind(v),
                Values::Boolean(v) => query.bind(v),
                Values::Bytes(v) => query.bind(v),
            };
        }
        self.rows = 0;
        self.bytes = 0;
        Ok(query.execute(target).await?.rows_affected())
    }
}

/// PostgreSQL's array type for a column of `kind`.
fn array_type(kind: Kind) -> &'static str {
    match kind {
        Kind::Integer => "int8[]",
        Kind::Double => "float8[]",
        Kind::Text => "text[]",
        Kind::Boolean => "bool[]",
        Kind::Bytes => "bytea[]",
    }
}

/// An identifier as both backends read it whatever it is called (`key`, `at` …).
pub fn quoted(name: &str) -> String {
    format!("\"{}\"", name.replace('"', "\"\""))
}

/// "table t, row (a = 'x', b = 2)": the row by its primary key, for errors.
fn row_name(plan: &TablePlan, row: &SqliteRow) -> String {
    let key: Vec<String> = plan
        .key
        .iter()
        .map(|&i| {
            let shown = row
                .try_get::<String, _>(i)
                .map(|s| format!("'{}'", s.replace('\0', "\\0")))
                .or_else(|_| row.try_get::<i64, _>(i).map(|n| n.to_string()))
                .unwrap_or_else(|_| "?".into());
            format!("{} = {shown}", plan.columns[i].0)
        })
        .collect();
    format!("table {}, row ({})", plan.name, key.join(", "))
}
