//! Staff accounts and their personal API tokens: created by admins (API), by the command line
//! and by the demo seed; each user manages their own tokens.
use serde::{Deserialize, Serialize};
use sqlx::{Connection, SqliteConnection};

use crate::auth::access::require_role;
use crate::auth::{password, token};
use crate::db;
use crate::db::tokens::ApiToken;
use crate::db::users::User;
use crate::domain::{Role, TokenId, UserId, Username, text};
use crate::error::{ApiError, Result};

/// A staff user as the API shows it (never the password hash).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct UserView {
    pub id: UserId,
    pub username: String,
    pub display_name: String,
    pub role: Role,
    pub disabled: bool,
    pub created_at: String,
}

impl From<User> for UserView {
    fn from(u: User) -> Self {
        UserView {
            id: u.id,
            username: u.username,
            display_name: u.display_name,
            role: u.role,
            disabled: u.disabled,
            created_at: u.created_at,
        }
    }
}

/// Changes an admin makes to a user; absent fields keep their value.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UpdateUser {
    #[serde(default)]
    pub display_name: Option<String>,
    /// A disabled user can neither sign in nor use tokens.
    #[serde(default)]
    pub disabled: Option<bool>,
}

/// A token, shown this once.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct NewToken {
    pub token: String,
    #[serde(flatten)]
    pub record: ApiToken,
}

/// Creates a user with a random password (no access check: callers are the admin API, the
/// command line and the demo seed); returns the user and the password (shown once).
pub async fn insert(
    conn: &mut SqliteConnection,
    username: &str,
    display_name: Option<&str>,
    role: Role,
) -> Result<(User, String)> {
    let username = Username::parse(username).map_err(|m| ApiError::invalid("username", m))?;
    let display = display_name.unwrap_or(username.as_str()).trim().to_string();
    text::no_nul(&display).map_err(|m| ApiError::invalid("display_name", m))?;
    if display.is_empty() || display.len() > 200 {
        return Err(ApiError::invalid(
            "display_name",
            "display name must be 1-200 characters",
        ));
    }
    if db::users::find_by_username(conn, username.as_str())
        .await?
        .is_some()
    {
        return Err(ApiError::Conflict {
            message: "that username is taken".into(),
            field: Some("username".into()),
        });
    }
    let secret = password::generate();
    let hash = password::hash(secret.clone()).await?;
    let user = db::users::insert(conn, username.as_str(), &display, role, &hash).await?;
    Ok((user, secret))
}

/// Creates a user (admins).
pub async fn create(
    conn: &mut SqliteConnection,
    caller: &User,
    username: &str,
    display_name: Option<&str>,
    role: Role,
) -> Result<(User, String)> {
    require_role(caller, Role::Admin)?;
    insert(conn, username, display_name, role).await
}

/// Every staff user (admins).
pub async fn list(conn: &mut SqliteConnection, caller: &User) -> Result<Vec<User>> {
    require_role(caller, Role::Admin)?;
    Ok(db::users::list(conn).await?)
}

/// Renames or disables a user (admins; nobody disables themselves).
pub async fn update(
    conn: &mut SqliteConnection,
    caller: &User,
    id: UserId,
    req: &UpdateUser,
) -> Result<User> {
    require_role(caller, Role::Admin)?;
    if let Some(name) = &req.display_name {
        text::no_nul(name).map_err(|m| ApiError::invalid("display_name", m))?;
    }
    if let Some(name) = &req.display_name
        && (name.trim().is_empty() || name.len() > 200)
    {
        return Err(ApiError::invalid(
            "display_name",
            "display name must be 1-200 characters",
        ));
    }
    if req.disabled == Some(true) && id == caller.id {
        return Err(ApiError::invalid("disabled", "you cannot disable yourself"));
    }
    let mut tx = conn.begin().await?;
    let n = db::users::update(
        &mut tx,
        id,
        req.display_name.as_deref().map(str::trim),
        req.disabled,
    )
    .await?;
    if n == 0 {
        return Err(ApiError::NotFound);
    }
    if req.disabled == Some(true) {
        // Disabling ends everything the user holds, so re-enabling brings none of it back.
        db::web_sessions::delete_for_user(&mut tx, id).await?;
        db::tokens::revoke_all_for_user(&mut tx, id).await?;
    }
    let user = db::users::find_by_id(&mut tx, id)
        .await?
        .ok_or(ApiError::NotFound)?;
    tx.commit().await?;
    Ok(user)
}

/// Creates a personal API token for a user; returns it with its record (the only time the
/// token is shown).
pub async fn issue_token(
    conn: &mut SqliteConnection,
    user: UserId,
    name: &str,
) -> Result<NewToken> {
    let name = name.trim();
    text::no_nul(name).map_err(|m| ApiError::invalid("name", m))?;
    if name.is_empty() || name.len() > 100 {
        return Err(ApiError::invalid(
            "name",
            "token name must be 1-100 characters",
        ));
    }
    let secret = token::generate(token::STAFF_PREFIX);
    let record = db::tokens::insert(conn, user, name, &token::hash(&secret)).await?;
    Ok(NewToken {
        token: secret,
        record,
    })
}

/// The caller's tokens.
pub async fn tokens(conn: &mut SqliteConnection, caller: &User) -> Result<Vec<ApiToken>> {
    Ok(db::tokens::list_for_user(conn, caller.id).await?)
}

/// Revokes one of the caller's tokens (404 when there is no such live token).
pub async fn revoke_token(conn: &mut SqliteConnection, caller: &User, id: TokenId) -> Result<()> {
    if db::tokens::revoke(conn, caller.id, id).await? {
        Ok(())
    } else {
        Err(ApiError::NotFound)
    }
}
