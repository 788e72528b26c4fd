//! The activity catalogue and the advice sets goals are made from: any staff member reads
//! them; admins add and retire options, therapists add advice sets.
//!
//! An option belongs to one of the groups and variants the engine's MDP defines, and its id
//! says which (`<group>.<variant>` built in, `<group>.<variant>.<name>` added): so every option
//! is ranked as its group and variant, and no addition can make a plan or a job fail. A retired
//! option stays in the catalogue for history (old logs are accepted and learned from, reports
//! show its title) but is no longer offered in plans and rankings.
use orirl::catalogue::Catalogue;
use orirl::features::{Group, Variant};
use protocol::CatalogueEntry;
use serde::Deserialize;
use sqlx::{AnyConnection, AnyPool};

use super::audit::{self, Actor};
use crate::auth::access::require_role;
use crate::cache::generation;
use crate::db;
use crate::db::advice_sets::AdviceSet;
pub use crate::db::catalogue::StoredOption;
use crate::db::users::User;
use crate::domain::{Action, AdviceSetKey, CatalogueName, Entity, OptionId, Role, text};
use crate::error::{ApiError, Result};

/// The catalogues' names.
pub async fn catalogues(conn: &mut AnyConnection) -> Result<Vec<String>> {
    Ok(db::catalogue::list_catalogues(conn).await?)
}

/// A catalogue's options, retired ones with the time they were retired (404 for an unknown
/// catalogue).
pub async fn options(
    conn: &mut AnyConnection,
    catalogue: &CatalogueName,
) -> Result<Vec<StoredOption>> {
    let options = db::catalogue::list_stored(conn, catalogue.as_str()).await?;
    if options.is_empty() {
        return Err(ApiError::NotFound);
    }
    Ok(options)
}

#[derive(Debug, Clone, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateOption {
    /// `<group>.<variant>.<name>`, e.g. `back.standing.wall` (the name: 1-40 lowercase
    /// letters, digits or `_`); group and variant must agree with `group` and `variant`.
    pub id: String,
    /// A body-part group of the engine: neck, pecs, traps, wrists, back, hips, hamstrings, toes.
    pub group: String,
    /// `standing` or `non_standing`.
    pub variant: String,
    pub title: String,
    pub instructions: String,
    #[serde(default)]
    pub media_url: Option<String>,
}

/// Checks a new option's fields (the error names the field) and makes its entry: a group and
/// variant the engine defines, an id `<group>.<variant>.<name>` that agrees with them.
pub fn parse_option(req: CreateOption) -> Result<CatalogueEntry> {
    let group = Group::parse(&req.group).map_err(|_| {
        ApiError::invalid(
            "group",
            format!(
                "`{}` is not a body-part group the engine defines ({})",
                req.group,
                crate::domain::group_names()
            ),
        )
    })?;
    let variant = Variant::parse(&req.variant).map_err(|_| {
        ApiError::invalid("variant", "variant must be `standing` or `non_standing`")
    })?;
    let id = OptionId::parse(&req.id).map_err(|m| ApiError::invalid("id", m))?;
    if id.group() != group {
        return Err(ApiError::invalid(
            "group",
            "group must match the id's group",
        ));
    }
    if id.variant() != variant {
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
    Ok(CatalogueEntry {
        id: id.to_string(),
        group: group.as_str().into(),
        variant: variant.as_str().into(),
        title: req.title.trim().into(),
        instructions: req.instructions.trim().into(),
        media_url: req.media_url,
    })
}

/// Adds an option to a catalogue (admins).
pub async fn create_option(
    pool: &AnyPool,
    caller: &User,
    catalogue: &CatalogueName,
    req: CreateOption,
) -> Result<CatalogueEntry> {
    require_role(caller, Role::Admin)?;
    let entry = parse_option(req)?;
    let mut tx = db::begin_write(pool).await?;
    if db::catalogue::list_options(&mut tx, catalogue.as_str())
        .await?
        .is_empty()
    {
        return Err(ApiError::NotFound);
    }
    if db::catalogue::get_option(&mut tx, catalogue.as_str(), &entry.id)
        .await?
        .is_some()
    {
        return Err(ApiError::Conflict {
            message: "an option with this id exists".into(),
            field: Some("id".into()),
        });
    }
    db::catalogue::insert_option(&mut tx, catalogue.as_str(), &entry).await?;
    record(
        &mut tx,
        caller,
        Action::Create,
        Entity::CatalogueOption,
        format!("{catalogue}/{}", entry.id),
    )
    .await?;
    generation::commit_catalogue(tx).await?;
    Ok(entry)
}

/// Retires an option (admins): it stays for history and old logs but is no longer offered.
/// Retiring a retired option changes nothing; see [`check_retire`] for what stays (409).
pub async fn retire_option(
    pool: &AnyPool,
    caller: &User,
    catalogue: &CatalogueName,
    option_id: &str,
) -> Result<StoredOption> {
    require_role(caller, Role::Admin)?;
    let mut tx = db::begin_write(pool).await?;
    let stored = db::catalogue::list_stored(&mut tx, catalogue.as_str()).await?;
    let option = stored
        .iter()
        .find(|o| o.entry.id == option_id)
        .ok_or(ApiError::NotFound)?;
    if option.retired_at.is_none() {
        let offered: Vec<CatalogueEntry> = stored
            .iter()
            .filter(|o| o.retired_at.is_none())
            .map(|o| o.entry.clone())
            .collect();
        check_retire(&offered, option_id)?;
        db::catalogue::retire(&mut tx, catalogue.as_str(), option_id, db::now()).await?;
        record(
            &mut tx,
            caller,
            Action::Retire,
            Entity::CatalogueOption,
            format!("{catalogue}/{option_id}"),
        )
        .await?;
    }
    let retired = db::catalogue::list_stored(&mut tx, catalogue.as_str())
        .await?
        .into_iter()
        .find(|o| o.entry.id == option_id)
        .ok_or(ApiError::NotFound)?;
    generation::commit_catalogue(tx).await?;
    Ok(retired)
}

/// The audit row of a catalogue change by `caller`: the catalogue serves every patient, so a
/// change names no patient.
async fn record(
    conn: &mut AnyConnection,
    caller: &User,
    action: Action,
    entity: Entity,
    id: String,
) -> Result<()> {
    audit::record(conn, Actor::User(caller.id), action, None, entity, Some(id)).await
}

/// Whether the offered option `id` may be retired: not the catalogue's last offered option, so
/// a plan always has something to offer (409 naming `option_id`). Any other retirement is
/// safe: the server ranks with the whole catalogue and offers what is not retired. (A robot
/// re-ranks offline with the offered options only; when they are no longer every group in
/// every variant its planner refuses them and it keeps the plan's order, with a warning.)
pub fn check_retire(offered: &[CatalogueEntry], id: &str) -> Result<()> {
    if offered.iter().all(|o| o.id == id) {
        return Err(ApiError::Conflict {
            message: "this is the catalogue's last offered option".into(),
            field: Some("option_id".into()),
        });
    }
    Ok(())
}

/// The engine's catalogue of stored options. Every option added since issue 13 is of a group
/// and variant the engine defines; one stored before that is not (the migration retired it)
/// is left out rather than failing every plan and job.
pub fn engine_catalogue(entries: &[CatalogueEntry]) -> anyhow::Result<Catalogue> {
    let known: Vec<CatalogueEntry> = entries
        .iter()
        .filter(|e| Group::parse(&e.group).is_ok() && Variant::parse(&e.variant).is_ok())
        .cloned()
        .collect();
    Ok(protocol::engine::catalogue(&known)?)
}

/// Every advice set.
pub async fn advice_sets(conn: &mut AnyConnection) -> Result<Vec<AdviceSet>> {
    Ok(db::advice_sets::list(conn).await?)
}

/// One advice set.
pub async fn advice_set(conn: &mut AnyConnection, key: &AdviceSetKey) -> Result<AdviceSet> {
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
    pool: &AnyPool,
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
    record(
        &mut tx,
        caller,
        Action::Create,
        Entity::AdviceSet,
        set.key.clone(),
    )
    .await?;
    generation::commit_catalogue(tx).await?;
    Ok(set)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn option(id: &str, group: &str, variant: &str) -> CreateOption {
        CreateOption {
            id: id.into(),
            group: group.into(),
            variant: variant.into(),
            title: "Wall slide".into(),
            instructions: "Slide down a wall.".into(),
            media_url: None,
        }
    }

    fn field(req: CreateOption) -> Option<String> {
        parse_option(req).err().and_then(|e| e.body().field)
    }

    #[test]
    fn an_added_option_is_of_a_group_and_variant_the_engine_defines() {
        let e = parse_option(option("back.standing.wall", "back", "standing")).unwrap();
        assert_eq!((e.group.as_str(), e.variant.as_str()), ("back", "standing"));
        assert_eq!(
            field(option("elbows.standing", "elbows", "standing")).as_deref(),
            Some("group")
        );
        assert_eq!(
            field(option("back.sitting", "back", "sitting")).as_deref(),
            Some("variant")
        );
        assert_eq!(
            field(option("hips.standing.x", "back", "standing")).as_deref(),
            Some("group")
        );
        assert_eq!(
            field(option("back.standing.", "back", "standing")).as_deref(),
            Some("id")
        );
    }

    #[test]
    fn the_last_offered_option_cannot_be_retired() {
        let entries = protocol::engine::catalogue_entries(&Catalogue::prehab_rsi());
        assert!(check_retire(&entries, "back.standing").is_ok());
        let e = check_retire(&entries[..1], &entries[0].id).unwrap_err();
        assert_eq!(e.body().field.as_deref(), Some("option_id"));
    }

    #[test]
    fn the_engine_catalogue_leaves_out_an_option_stored_before_groups_were_checked() {
        let mut entries = protocol::engine::catalogue_entries(&Catalogue::prehab_rsi());
        let mut elbows = entries[0].clone();
        elbows.id = "elbows.standing".into();
        elbows.group = "elbows".into();
        entries.push(elbows);
        assert_eq!(engine_catalogue(&entries).unwrap().len(), 16);
    }
}
