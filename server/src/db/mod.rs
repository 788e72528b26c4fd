//! The database: opening it, migrations, and one module of SQL per entity.
//!
//! Every query is a free async function over `&mut AnyConnection`; the caller (a handler) owns
//! the transaction. Queries are checked at run time (`query_as` + `FromRow`) so a clean clone
//! builds without a database or offline query data.
//!
//! # One SQL text for SQLite and PostgreSQL
//!
//! `--db` names a SQLite file (the default, embedded) or a `postgres://` URL (several replicas
//! sharing one store). Both run through sqlx's `Any` driver (`AnyPool`, `AnyConnection`): each
//! query is written once, with numbered `$1` placeholders, which SQLite reads as well. The
//! alternatives were worse: functions generic over `sqlx::Database` need bounds for every bound
//! and decoded type on every function up through the services and handlers, and an enum over
//! two pools means writing each of the ~100 queries twice or a dialect layer of our own.
//!
//! What `Any` costs, and how it is met:
//! - It binds and reads only booleans, integers, floats, text and bytes. Ids, times, enums and
//!   JSON were stored as text all along; their conversions live in `crate::domain::stored` and
//!   [`Json`].
//! - Its SQLite side refuses a result column *declared* `BOOLEAN` (sqlx's `Any` knows no such
//!   SQLite type), so boolean columns are read as `CAST(col AS INTEGER) AS col` into [`Flag`],
//!   which takes PostgreSQL's `BOOLEAN` or SQLite's integer. Bound `bool`s work on both.
//! - Where the SQL truly differs it is written once per backend, nowhere else: the migrations
//!   (`migrations/` for SQLite, `migrations/postgres/` with the same versions and the same
//!   tables and columns, `BIGINT`, `DOUBLE PRECISION`, real `BOOLEAN`s; the e2e suite checks
//!   they agree), [`begin_write`], [`backup`] (SQLite only) and the row lock of
//!   [`jobs::claim_next`] (`FOR UPDATE SKIP LOCKED`, which SQLite lacks and does not need).
//! - The rest is SQL both accept: SQLite's implicit `rowid` (the insertion order of audit
//!   entries and catalogue options) is a real identity column named `rowid` on PostgreSQL;
//!   "the later of two times" is a `CASE`, not SQLite's two-argument `MAX`; upserts are
//!   `ON CONFLICT`; a lookup by text holding a NUL answers "none" before PostgreSQL is asked
//!   ([`storable`]).
//!
//! Both backends keep text order as SQLite's byte order only if PostgreSQL's collation is `C`:
//! create the database with `LC_COLLATE 'C'` (the e2e harness does), or ordering by name
//! follows the locale.
use time::OffsetDateTime;

pub mod advice_sets;
pub mod audit;
pub mod catalogue;
pub mod drift;
pub mod goals;
pub mod jobs;
pub mod models;
mod open;
pub mod patients;
pub mod plans;
pub mod robots;
pub mod sessions;
pub mod stats;
pub mod submissions;
pub mod tokens;
pub mod users;
mod values;
pub mod web_sessions;

pub use open::{Backend, Location, backend, backup, begin_write, connect, migrator};
pub(crate) use open::{private_dir, private_file};
pub use values::{Flag, Json};

/// Whether `text` can equal a stored text. No stored text holds a NUL (`domain::text::no_nul`
/// refuses one before every write), and PostgreSQL, whose text cannot hold one, fails a query
/// that binds it; so a lookup by such text answers "none" before asking, as SQLite would.
pub fn storable(text: &str) -> bool {
    !text.contains('\0')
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
