//! The two migration sets (`migrations/` for SQLite, `migrations/postgres/`) define the same
//! tables with the same columns, nullability and (mapped) types, so one SQL text serves both.
//! Needs PostgreSQL (the tests start their own cluster, see `robota_e2e::testdb`).
use std::collections::BTreeMap;

/// table → column → (type in one vocabulary, "key" / "not null" / "null"). Primary-key
/// columns are compared as keys: PostgreSQL makes them NOT NULL, SQLite only where written.
type Schema = BTreeMap<String, BTreeMap<String, (String, &'static str)>>;

fn nullability(key: bool, not_null: bool) -> &'static str {
    match (key, not_null) {
        (true, _) => "key",
        (false, true) => "not null",
        (false, false) => "null",
    }
}

fn kind(sql_type: &str) -> String {
    match sql_type.to_ascii_lowercase().as_str() {
        // SQLite's INTEGER is 64-bit: PostgreSQL's BIGINT.
        "integer" | "bigint" => "integer".into(),
        "text" => "text".into(),
        "boolean" => "boolean".into(),
        "double precision" => "double".into(),
        other => panic!("a column type neither migration set should use: {other}"),
    }
}

async fn sqlite_schema() -> Schema {
    let dir = tempfile::tempdir().unwrap();
    let pool = server::db::connect(dir.path().join("robota.db"))
        .await
        .unwrap();
    let rows: Vec<(String, String, String, i64, i64)> = sqlx::query_as(
        "SELECT m.name, p.name, p.type, p.\"notnull\", p.pk FROM sqlite_master m, \
         pragma_table_info(m.name) p WHERE m.type = 'table' AND m.name NOT LIKE 'sqlite_%' \
         AND m.name <> '_sqlx_migrations'",
    )
    .fetch_all(&pool)
    .await
    .unwrap();
    let mut schema = Schema::new();
    for (table, column, ty, not_null, pk) in rows {
        let null = nullability(pk > 0, not_null != 0);
        schema
            .entry(table)
            .or_default()
            .insert(column, (kind(&ty), null));
    }
    pool.close().await;
    schema
}

async fn postgres_schema() -> Schema {
    let db = robota_e2e::testdb::cluster().create_database().await;
    let pool = server::db::connect(&db).await.unwrap();
    let rows: Vec<(String, String, String, String, bool)> = sqlx::query_as(
        "SELECT c.table_name::text, c.column_name::text, c.data_type::text, \
         c.is_nullable::text, EXISTS (SELECT 1 FROM information_schema.key_column_usage k \
         JOIN information_schema.table_constraints t ON t.constraint_name = k.constraint_name \
         AND t.table_name = k.table_name AND t.constraint_type = 'PRIMARY KEY' \
         WHERE k.table_name = c.table_name AND k.column_name = c.column_name) \
         FROM information_schema.columns c WHERE c.table_schema = 'public' \
         AND c.table_name <> '_sqlx_migrations'",
    )
    .fetch_all(&pool)
    .await
    .unwrap();
    let mut schema = Schema::new();
    for (table, column, ty, nullable, key) in rows {
        // SQLite's implicit rowid, a real column where queries order by insertion.
        if column == "rowid" {
            continue;
        }
        let null = nullability(key, nullable == "NO");
        schema
            .entry(table)
            .or_default()
            .insert(column, (kind(&ty), null));
    }
    pool.close().await;
    schema
}

#[tokio::test]
async fn sqlite_and_postgres_migrations_define_the_same_tables_and_columns() {
    let sqlite = sqlite_schema().await;
    let postgres = postgres_schema().await;
    assert_eq!(sqlite, postgres);
    // sqlx's own `_sqlx_migrations` differs by design (timestamps, bytes) and is left out.
    assert!(
        sqlite.contains_key("audit_log") && sqlite.len() > 15,
        "{sqlite:?}"
    );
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
