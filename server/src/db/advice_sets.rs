//! Advice sets (tasks) and the groups each targets.
use serde::Serialize;
use sqlx::AnyConnection;

use crate::domain::UserId;

/// An advice set with its target groups.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct AdviceSet {
    pub key: String,
    pub catalogue: String,
    pub title: String,
    pub advice_text: String,
    pub target_groups: Vec<String>,
    pub builtin: bool,
}

#[derive(sqlx::FromRow)]
struct Row {
    key: String,
    catalogue: String,
    title: String,
    advice_text: String,
    #[sqlx(try_from = "super::Flag")]
    builtin: bool,
}

async fn groups(conn: &mut AnyConnection, key: &str) -> sqlx::Result<Vec<String>> {
    sqlx::query_scalar(
        "SELECT body_group FROM advice_set_groups WHERE advice_set = $1 ORDER BY body_group",
    )
    .bind(key)
    .fetch_all(conn)
    .await
}

pub async fn list(conn: &mut AnyConnection) -> sqlx::Result<Vec<AdviceSet>> {
    let rows: Vec<Row> = sqlx::query_as(
        "SELECT key, catalogue, title, advice_text, CAST(builtin AS INTEGER) AS builtin \
         FROM advice_sets \
         ORDER BY builtin DESC, created_at, key",
    )
    .fetch_all(&mut *conn)
    .await?;
    let mut out = Vec::with_capacity(rows.len());
    for r in rows {
        let target_groups = groups(conn, &r.key).await?;
        out.push(AdviceSet {
            key: r.key,
            catalogue: r.catalogue,
            title: r.title,
            advice_text: r.advice_text,
            target_groups,
            builtin: r.builtin,
        });
    }
    Ok(out)
}

pub async fn get(conn: &mut AnyConnection, key: &str) -> sqlx::Result<Option<AdviceSet>> {
    if !super::storable(key) {
        return Ok(None);
    }
    let row: Option<Row> = sqlx::query_as(
        "SELECT key, catalogue, title, advice_text, CAST(builtin AS INTEGER) AS builtin \
         FROM advice_sets WHERE key = $1",
    )
    .bind(key)
    .fetch_optional(&mut *conn)
    .await?;
    let Some(r) = row else { return Ok(None) };
    let target_groups = groups(conn, &r.key).await?;
    Ok(Some(AdviceSet {
        key: r.key,
        catalogue: r.catalogue,
        title: r.title,
        advice_text: r.advice_text,
        target_groups,
        builtin: r.builtin,
    }))
}

pub async fn insert(
    conn: &mut AnyConnection,
    set: &AdviceSet,
    created_by: UserId,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO advice_sets (key, catalogue, title, advice_text, builtin, created_by, created_at) \
         VALUES ($1, $2, $3, $4, FALSE, $5, $6)",
    )
    .bind(&set.key)
    .bind(&set.catalogue)
    .bind(&set.title)
    .bind(&set.advice_text)
    .bind(created_by)
    .bind(super::now())
    .execute(&mut *conn)
    .await?;
    for g in &set.target_groups {
        sqlx::query("INSERT INTO advice_set_groups (advice_set, body_group) VALUES ($1, $2)")
            .bind(&set.key)
            .bind(g)
            .execute(&mut *conn)
            .await?;
    }
    Ok(())
}

/// The groups that have at least one option in a catalogue.
pub async fn catalogue_groups(
    conn: &mut AnyConnection,
    catalogue: &str,
) -> sqlx::Result<Vec<String>> {
    if !super::storable(catalogue) {
        return Ok(Vec::new());
    }
    sqlx::query_scalar(
        "SELECT DISTINCT body_group FROM catalogue_options WHERE catalogue = $1 ORDER BY body_group",
    )
    .bind(catalogue)
    .fetch_all(conn)
    .await
}
