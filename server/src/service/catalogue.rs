//! The activity catalogue and the advice sets goals are made from: any staff member reads
//! them; admins add options, therapists add advice sets.
use protocol::CatalogueEntry;
use serde::Deserialize;
use sqlx::{SqliteConnection, SqlitePool};

use crate::auth::access::require_role;
use crate::db;
use crate::db::advice_sets::AdviceSet;
use crate::db::users::User;
use crate::domain::{AdviceSetKey, CatalogueName, OptionId, Role, text};
use crate::error::{ApiError, Result};

/// The catalogues' names.
pub async fn catalogues(conn: &mut SqliteConnection) -> Result<Vec<String>> {
    Ok(db::catalogue::list_catalogues(conn).await?)
}

/// A catalogue's options (404 for an unknown catalogue).
pub async fn options(
    conn: &mut SqliteConnection,
    catalogue: &CatalogueName,
) -> Result<Vec<CatalogueEntry>> {
    let options = db::catalogue::list_options(conn, catalogue.as_str()).await?;
    if options.is_empty() {
        return Err(ApiError::NotFound);
    }
    Ok(options)
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateOption {
    /// `<group>.<variant>`; must agree with `group` and `variant`.
    pub id: String,
    pub group: String,
    /// `standing` or `non_standing`.
    pub variant: String,
    pub title: String,
    pub instructions: String,
    #[serde(default)]
    pub media_url: Option<String>,
}

/// Adds an option to a catalogue (admins).
pub async fn create_option(
    pool: &SqlitePool,
    caller: &User,
    catalogue: &CatalogueName,
    req: CreateOption,
) -> Result<CatalogueEntry> {
    require_role(caller, Role::Admin)?;
    let id = OptionId::parse(&req.id).map_err(|m| ApiError::invalid("id", m))?;
    if id.group() != req.group {
        return Err(ApiError::invalid(
            "group",
            "group must match the id's group",
        ));
    }
    if id.variant() != req.variant {
        return Err(ApiError::invalid(
            "variant",
            "variant must match the id's variant",
        ));
    }
    if req.title.trim().is_empty() || req.title.len() > 200 {
        return Err(ApiError::invalid("title", "title must be 1-200 characters"));
    }
    if req.instructions.trim().is_empty() || req.instructions.len() > 4000 {
        return Err(ApiError::invalid(
            "instructions",
            "instructions must be 1-4000 characters",
        ));
    }
    text::no_nul(&req.title).map_err(|m| ApiError::invalid("title", m))?;
    text::no_nul(&req.instructions).map_err(|m| ApiError::invalid("instructions", m))?;
    if let Some(url) = &req.media_url {
        text::media_url(url).map_err(|m| ApiError::invalid("media_url", m))?;
    }
    let mut tx = db::begin_write(pool).await?;
    if db::catalogue::list_options(&mut tx, catalogue.as_str())
        .await?
        .is_empty()
    {
        return Err(ApiError::NotFound);
    }
    if db::catalogue::get_option(&mut tx, catalogue.as_str(), id.as_str())
        .await?
        .is_some()
    {
        return Err(ApiError::Conflict {
            message: "an option with this id exists".into(),
            field: Some("id".into()),
        });
    }
    let entry = CatalogueEntry {
        id: id.to_string(),
        group: req.group,
        variant: req.variant,
        title: req.title.trim().into(),
        instructions: req.instructions.trim().into(),
        media_url: req.media_url,
    };
    db::catalogue::insert_option(&mut tx, catalogue.as_str(), &entry).await?;
    tx.commit().await?;
    Ok(entry)
}

/// Every advice set.
pub async fn advice_sets(conn: &mut SqliteConnection) -> Result<Vec<AdviceSet>> {
    Ok(db::advice_sets::list(conn).await?)
}

/// One advice set.
pub async fn advice_set(conn: &mut SqliteConnection, key: &AdviceSetKey) -> Result<AdviceSet> {
    db::advice_sets::get(conn, key.as_str())
        .await?
        .ok_or(ApiError::NotFound)
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateAdviceSet {
    /// Lowercase letters, digits and `_`, e.g. `shoulder_stiffness`.
    pub key: String,
    pub title: String,
    /// Default advice text for goals of this set.
    pub advice_text: String,
    /// Body-part groups of the catalogue this set targets (at least one).
    pub target_groups: Vec<String>,
    /// Default `prehab-rsi`.
    #[serde(default)]
    pub catalogue: Option<String>,
}

/// Adds an advice set (therapists).
pub async fn create_advice_set(
    pool: &SqlitePool,
    caller: &User,
    req: CreateAdviceSet,
) -> Result<AdviceSet> {
    require_role(caller, Role::Therapist)?;
    let key_ok = (2..=64).contains(&req.key.len())
        && req
            .key
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if !key_ok {
        return Err(ApiError::invalid(
            "key",
            "key must be 2-64 lowercase letters, digits or `_`",
        ));
    }
    if req.title.trim().is_empty() || req.title.len() > 200 {
        return Err(ApiError::invalid("title", "title must be 1-200 characters"));
    }
    text::no_nul(&req.title).map_err(|m| ApiError::invalid("title", m))?;
    text::no_nul(&req.advice_text).map_err(|m| ApiError::invalid("advice_text", m))?;
    if req.advice_text.trim().is_empty() || req.advice_text.len() > 4000 {
        return Err(ApiError::invalid(
            "advice_text",
            "advice text must be 1-4000 characters",
        ));
    }
    let catalogue = req
        .catalogue
        .unwrap_or_else(|| protocol::CATALOGUE_PREHAB_RSI.to_string());
    let mut tx = db::begin_write(pool).await?;
    let known = db::advice_sets::catalogue_groups(&mut tx, &catalogue).await?;
    if known.is_empty() {
        return Err(ApiError::invalid("catalogue", "no such catalogue"));
    }
    if req.target_groups.is_empty() {
        return Err(ApiError::invalid(
            "target_groups",
            "name at least one body-part group",
        ));
    }
    let mut groups: Vec<String> = Vec::new();
    for (i, g) in req.target_groups.iter().enumerate() {
        if !known.contains(g) {
            return Err(ApiError::invalid(
                format!("target_groups[{i}]"),
                format!("`{g}` is not a group of catalogue {catalogue}"),
            ));
        }
        if !groups.contains(g) {
            groups.push(g.clone());
        }
    }
    if db::advice_sets::get(&mut tx, &req.key).await?.is_some() {
        return Err(ApiError::Conflict {
            message: "an advice set with this key exists".into(),
            field: Some("key".into()),
        });
    }
    groups.sort();
    let set = AdviceSet {
        key: req.key,
        catalogue,
        title: req.title.trim().into(),
        advice_text: req.advice_text.trim().into(),
        target_groups: groups,
        builtin: false,
    };
    db::advice_sets::insert(&mut tx, &set, caller.id).await?;
    tx.commit().await?;
    Ok(set)
}
