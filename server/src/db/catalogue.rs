//! Activity catalogues and their options.
use protocol::CatalogueEntry;
use sqlx::SqliteConnection;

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

/// The options of a catalogue in feature order of their groups as first seeded, then id.
pub async fn list_options(
    conn: &mut SqliteConnection,
    catalogue: &str,
) -> sqlx::Result<Vec<CatalogueEntry>> {
    let rows: Vec<OptionRow> = sqlx::query_as(
        "SELECT id, body_group, variant, title, instructions, media_url FROM catalogue_options \
         WHERE catalogue = ? ORDER BY created_at, rowid",
    )
    .bind(catalogue)
    .fetch_all(conn)
    .await?;
    Ok(rows.into_iter().map(Into::into).collect())
}

pub async fn get_option(
    conn: &mut SqliteConnection,
    catalogue: &str,
    id: &str,
) -> sqlx::Result<Option<CatalogueEntry>> {
    let row: Option<OptionRow> = sqlx::query_as(
        "SELECT id, body_group, variant, title, instructions, media_url FROM catalogue_options \
         WHERE catalogue = ? AND id = ?",
    )
    .bind(catalogue)
    .bind(id)
    .fetch_optional(conn)
    .await?;
    Ok(row.map(Into::into))
}

/// The names of all catalogues.
pub async fn list_catalogues(conn: &mut SqliteConnection) -> sqlx::Result<Vec<String>> {
    sqlx::query_scalar("SELECT DISTINCT catalogue FROM catalogue_options ORDER BY catalogue")
        .fetch_all(conn)
        .await
}

pub async fn insert_option(
    conn: &mut SqliteConnection,
    catalogue: &str,
    entry: &CatalogueEntry,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO catalogue_options (catalogue, id, body_group, variant, title, instructions, \
         media_url, builtin, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, FALSE, ?)",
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
