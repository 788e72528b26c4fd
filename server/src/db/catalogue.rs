//! Activity catalogues and their options.
use protocol::CatalogueEntry;
use sqlx::AnyConnection;

#[derive(Debug, Clone, sqlx::FromRow)]
struct OptionRow {
    id: String,
    body_group: String,
    variant: String,
    title: String,
    instructions: String,
    media_url: Option<String>,
}

impl From<OptionRow> for CatalogueEntry {
    fn from(r: OptionRow) -> Self {
        CatalogueEntry {
            id: r.id,
            group: r.body_group,
            variant: r.variant,
            title: r.title,
            instructions: r.instructions,
            media_url: r.media_url,
        }
    }
}

/// An option as stored: the entry and, once retired, when.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StoredOption {
    #[serde(flatten)]
    pub entry: CatalogueEntry,
    /// When an admin retired it (no longer offered, kept for history); `None`: offered.
    pub retired_at: Option<String>,
}

#[derive(sqlx::FromRow)]
struct StoredRow {
    #[sqlx(flatten)]
    option: OptionRow,
    retired_at: Option<String>,
}

/// Every option of a catalogue, retired ones too (history: old logs, reports, inference), in
/// the order they were added.
pub async fn list_options(
    conn: &mut AnyConnection,
    catalogue: &str,
) -> sqlx::Result<Vec<CatalogueEntry>> {
    if !super::storable(catalogue) {
        return Ok(Vec::new());
    }
    let rows: Vec<OptionRow> = sqlx::query_as(
        "SELECT id, body_group, variant, title, instructions, media_url FROM catalogue_options \
         WHERE catalogue = $1 ORDER BY created_at, rowid",
    )
    .bind(catalogue)
    .fetch_all(conn)
    .await?;
    Ok(rows.into_iter().map(Into::into).collect())
}

pub async fn get_option(
    conn: &mut AnyConnection,
    catalogue: &str,
    id: &str,
) -> sqlx::Result<Option<CatalogueEntry>> {
    if !super::storable(catalogue) || !super::storable(id) {
        return Ok(None);
    }
    let row: Option<OptionRow> = sqlx::query_as(
        "SELECT id, body_group, variant, title, instructions, media_url FROM catalogue_options \
         WHERE catalogue = $1 AND id = $2",
    )
    .bind(catalogue)
    .bind(id)
    .fetch_optional(conn)
    .await?;
    Ok(row.map(Into::into))
}

/// The options a catalogue offers now (not retired), in the order they were added.
pub async fn list_offered(
    conn: &mut AnyConnection,
    catalogue: &str,
) -> sqlx::Result<Vec<CatalogueEntry>> {
    if !super::storable(catalogue) {
        return Ok(Vec::new());
    }
    let rows: Vec<OptionRow> = sqlx::query_as(
        "SELECT id, body_group, variant, title, instructions, media_url FROM catalogue_options \
         WHERE catalogue = $1 AND retired_at IS NULL ORDER BY created_at, rowid",
    )
    .bind(catalogue)
    .fetch_all(conn)
    .await?;
    Ok(rows.into_iter().map(Into::into).collect())
}

/// Every option of a catalogue with its retirement, in the order they were added.
pub async fn list_stored(
    conn: &mut AnyConnection,
    catalogue: &str,
) -> sqlx::Result<Vec<StoredOption>> {
    if !super::storable(catalogue) {
        return Ok(Vec::new());
    }
    let rows: Vec<StoredRow> = sqlx::query_as(
        "SELECT id, body_group, variant, title, instructions, media_url, retired_at \
         FROM catalogue_options WHERE catalogue = $1 ORDER BY created_at, rowid",
    )
    .bind(catalogue)
    .fetch_all(conn)
    .await?;
    Ok(rows
        .into_iter()
        .map(|r| StoredOption {
            entry: r.option.into(),
            retired_at: r.retired_at,
        })
        .collect())
}

/// Retires an option at `at` (kept if it was retired already); whether the option exists.
pub async fn retire(
    conn: &mut AnyConnection,
    catalogue: &str,
    id: &str,
    at: crate::domain::Timestamp,
) -> sqlx::Result<bool> {
    let done = sqlx::query(
        "UPDATE catalogue_options SET retired_at = COALESCE(retired_at, $1) \
         WHERE catalogue = $2 AND id = $3",
    )
    .bind(at)
    .bind(catalogue)
    .bind(id)
    .execute(conn)
    .await?;
    Ok(done.rows_affected() == 1)
}

/// The names of all catalogues.
pub async fn list_catalogues(conn: &mut AnyConnection) -> sqlx::Result<Vec<String>> {
    sqlx::query_scalar("SELECT DISTINCT catalogue FROM catalogue_options ORDER BY catalogue")
        .fetch_all(conn)
        .await
}

pub async fn insert_option(
    conn: &mut AnyConnection,
    catalogue: &str,
    entry: &CatalogueEntry,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO catalogue_options (catalogue, id, body_group, variant, title, instructions, \
         media_url, builtin, created_at) VALUES ($1, $2, $3, $4, $5, $6, $7, FALSE, $8)",
    )
    .bind(catalogue)
    .bind(&entry.id)
    .bind(&entry.group)
    .bind(&entry.variant)
    .bind(&entry.title)
    .bind(&entry.instructions)
    .bind(&entry.media_url)
    .bind(super::now())
    .execute(conn)
    .await?;
    Ok(())
}
