//! The two migration sets (`migrations/` for SQLite, `migrations/postgres/`) define the same
//! tables with the same columns, nullability and (mapped) types, so one SQL text serves both.
//! Needs PostgreSQL (the tests start their own cluster, see `robota_e2e::testdb`).
//! The readers are the ones `server migrate-to-postgres` copies by (`server::to_postgres::schema`).
use server::db::Location;
use server::to_postgres::schema;
use sqlx::{ConnectOptions, Connection};

async fn sqlite_schema() -> schema::Schema {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("robota.db");
    server::db::connect(&file).await.unwrap().close().await;
    let mut conn = sqlx::sqlite::SqliteConnectOptions::new()
        .filename(&file)
        .connect()
        .await
        .unwrap();
    let schema = schema::sqlite(&mut conn).await.unwrap();
    conn.close().await.unwrap();
    schema
}

async fn postgres_schema() -> schema::Schema {
    let db = robota_e2e::testdb::fresh_postgres_db().await;
    server::db::connect(&db).await.unwrap().close().await;
    let Location::Postgres(url) = db else {
        unreachable!()
    };
    let mut conn = sqlx::PgConnection::connect(&url).await.unwrap();
    let schema = schema::postgres(&mut conn).await.unwrap();
    conn.close().await.unwrap();
    schema
}

#[tokio::test]
async fn sqlite_and_postgres_migrations_define_the_same_tables_and_columns() {
    let sqlite = sqlite_schema().await;
    let postgres = postgres_schema().await;
    assert_eq!(
        schema::differences(&sqlite, &postgres),
        Vec::<String>::new()
    );
    // sqlx's own `_sqlx_migrations` differs by design (timestamps, bytes) and is left out.
    assert!(
        sqlite.contains_key("audit_log") && sqlite.len() > 15,
        "{sqlite:?}"
    );
    assert!(!sqlite.contains_key(schema::MIGRATIONS_TABLE));
    // The insertion order of audit entries is SQLite's implicit rowid, a generated column there.
    assert!(schema::has_rowid(&postgres, &sqlite, "audit_log"));
}

#[test]
fn both_migration_sets_have_the_same_versions_and_names() {
    let names = |dir: &str| -> Vec<String> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .flatten()
            .filter(|e| e.path().is_file())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    };
    let sqlite = names("../migrations");
    assert!(sqlite.len() > 5, "{sqlite:?}");
    assert_eq!(sqlite, names("../migrations/postgres"));
}
