//! `server migrate-to-postgres --from FILE.db --to postgres://…`: moves a clinic from its
//! SQLite file into an empty PostgreSQL database.
pub mod schema;
