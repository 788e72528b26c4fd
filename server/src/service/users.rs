//! Staff accounts and their personal API tokens: created by admins (API), by the command line
//! and by the demo seed; each user manages their own tokens.
use serde::{Deserialize, Serialize};
use sqlx::{AnyConnection, AnyPool, Connection};

use super::audit::{self, Actor};
use crate::auth::access::require_role;
use crate::auth::rate_limit::LoginLimiter;
use crate::auth::{password, token};
use crate::db;
use crate::db::patients::StaffLink;
use crate::db::tokens::ApiToken;
use crate::db::users::User;
use crate::domain::{Action, Entity, Role, Timestamp, TokenId, UserId, Username, text};
use crate::error::{ApiError, Result};

/// A staff user as the API shows it (never the password hash).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct UserView {
    pub id: UserId,
    pub username: String,
    pub display_name: String,
    pub role: Role,
    pub disabled: bool,
    pub created_at: Timestamp,
    /// The user still holds a one-time password and must set their own at sign-in.
    pub must_change_password: bool,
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
            must_change_password: u.must_change_password,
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

/// Creates a user with a random password they keep (no access check: callers are the demo
/// seed, whose credentials file is the point, and test fixtures); returns the user and the
/// password.
pub async fn insert(
    conn: &mut AnyConnection,
    username: &str,
    display_name: Option<&str>,
    role: Role,
) -> Result<(User, String)> {
    insert_with(conn, username, display_name, role, false).await
}

/// Creates a user with a one-time password (no access check: the command line's
/// `create-user`); the user must replace it at their first sign-in.
pub async fn insert_one_time(
    conn: &mut AnyConnection,
    username: &str,
    display_name: Option<&str>,
    role: Role,
) -> Result<(User, String)> {
    insert_with(conn, username, display_name, role, true).await
}

async fn insert_with(
    conn: &mut AnyConnection,
    username: &str,
    display_name: Option<&str>,
    role: Role,
    one_time: bool,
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
    let user = db::users::insert(conn, username.as_str(), &display, role, &hash, one_time).await?;
    Ok((user, secret))
}

/// Creates a user (admins) with a one-time password: the admin sees it, so the user must
/// replace it at their first sign-in. The creation is an audit row, which the therapists of
/// every patient the user is later linked to see ([`super::patients::staff_history`]).
pub async fn create(
    pool: &AnyPool,
    caller: &User,
    username: &str,
    display_name: Option<&str>,
    role: Role,
) -> Result<(User, String)> {
    require_role(caller, Role::Admin)?;
    let mut tx = db::begin_write(pool).await?;
    let (user, password) = insert_with(&mut tx, username, display_name, role, true).await?;
    audit::record(
        &mut tx,
        Actor::User(caller.id),
        Action::Create,
        None,
        Entity::User,
        Some(user.id.to_string()),
    )
    .await?;
    tx.commit().await?;
    Ok((user, password))
}

/// Shortest and longest password a user may choose.
pub const PASSWORD_CHARS: std::ops::RangeInclusive<usize> = 12..=128;

/// The rules for a password a user chooses: 12-128 characters, no control characters, at
/// least 5 different characters, and not containing the username.
pub fn check_new_password(username: &str, new: &str) -> std::result::Result<(), String> {
    let chars = new.chars().count();
    if !PASSWORD_CHARS.contains(&chars) {
        return Err(format!(
            "a password has {}-{} characters",
            PASSWORD_CHARS.start(),
            PASSWORD_CHARS.end()
        ));
    }
    if new.chars().any(char::is_control) {
        return Err("a password has no control characters".into());
    }
    let distinct: std::collections::HashSet<char> = new.chars().collect();
    if distinct.len() < 5 {
        return Err("a password has at least 5 different characters".into());
    }
    if new.to_lowercase().contains(&username.to_lowercase()) {
        return Err("a password does not contain the username".into());
    }
    Ok(())
}

/// Replaces the password of `user`, whose `old` password the caller has verified; `field`
/// names the new password in the request. Clears the one-time flag and writes the audit row.
/// Replaces the password and ends the user's other browser sessions: whoever knew the old
/// password is signed out everywhere but `keep` (the CSRF token of the session making the
/// change; `None` from the API, which runs on tokens, ends them all).
async fn replace_password(
    pool: &AnyPool,
    user: &User,
    old: &str,
    new: &str,
    field: &str,
    keep: Option<&str>,
) -> Result<()> {
    check_new_password(&user.username, new).map_err(|m| ApiError::invalid(field, m))?;
    if new == old {
        return Err(ApiError::invalid(field, "the new password is the old one"));
    }
    let hash = password::hash(new.to_string()).await?;
    let mut tx = db::begin_write(pool).await?;
    db::users::set_password_hash(&mut tx, user.id, &hash).await?;
    match keep {
        Some(csrf) => db::web_sessions::delete_others_of_user(&mut tx, user.id, csrf).await?,
        None => db::web_sessions::delete_for_user(&mut tx, user.id).await?,
    }
    audit::record(
        &mut tx,
        Actor::User(user.id),
        Action::ChangePassword,
        None,
        Entity::User,
        Some(user.id.to_string()),
    )
    .await?;
    tx.commit().await?;
    Ok(())
}

/// Sets a new password at sign-in: `user` has just signed in with `old` (the login check
/// verified it), and `new` replaces it (422 naming `new_password` when it breaks the rules).
pub async fn set_password_at_sign_in(
    pool: &AnyPool,
    user: &User,
    old: &str,
    new: &str,
) -> Result<()> {
    replace_password(pool, user, old, new, "new_password", None).await
}

/// Changes the caller's own password (any staff, also one still holding a one-time
/// password): 422 naming `current` when it is wrong, `new` when the new one breaks the rules.
/// A wrong `current` is a guess at the password: it counts towards the sign-in limits of
/// `client` and the username (429 beyond them), so a stolen session cannot try passwords here
/// faster than at the sign-in. The caller's other browser sessions end; `keep` names the one
/// making the change by its CSRF token (`None` from the API).
pub async fn change_password(
    pool: &AnyPool,
    limiter: &LoginLimiter,
    client: &str,
    caller: &User,
    current: &str,
    new: &str,
    keep: Option<&str>,
) -> Result<()> {
    let attempt = limiter
        .begin(client, &caller.username)
        .map_err(|_| ApiError::TooManyRequests)?;
    if !password::verify(current.to_string(), caller.password_hash.clone()).await? {
        drop(attempt);
        return Err(ApiError::invalid(
            "current",
            "the current password is wrong",
        ));
    }
    attempt.succeeded();
    replace_password(pool, caller, current, new, "new", keep).await
}

/// Every staff user (admins).
pub async fn list(conn: &mut AnyConnection, caller: &User) -> Result<Vec<User>> {
    require_role(caller, Role::Admin)?;
    Ok(db::users::list(conn).await?)
}

/// Renames or disables a user (admins; nobody disables themselves).
pub async fn update(
    conn: &mut AnyConnection,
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
    audit::record(
        &mut tx,
        Actor::User(caller.id),
        Action::Update,
        None,
        Entity::User,
        Some(id.to_string()),
    )
    .await?;
    let user = db::users::find_by_id(&mut tx, id)
        .await?
        .ok_or(ApiError::NotFound)?;
    tx.commit().await?;
    Ok(user)
}

/// Gives a user a new one-time password (admins; not themselves: their own password is changed
/// on the password page). The user must replace it at their next sign-in, their page sessions
/// end at once, and until then their API tokens answer `password_change_required`. Returns the
/// user and the password, shown this once.
pub async fn reset_password(pool: &AnyPool, caller: &User, id: UserId) -> Result<(User, String)> {
    require_role(caller, Role::Admin)?;
    if id == caller.id {
        return Err(ApiError::invalid(
            "user_id",
            "change your own password on the password page",
        ));
    }
    let secret = password::generate();
    let hash = password::hash(secret.clone()).await?;
    let mut tx = db::begin_write(pool).await?;
    if db::users::set_one_time_password(&mut tx, id, &hash).await? == 0 {
        return Err(ApiError::NotFound);
    }
    db::web_sessions::delete_for_user(&mut tx, id).await?;
    audit::record(
        &mut tx,
        Actor::User(caller.id),
        Action::ResetPassword,
        None,
        Entity::User,
        Some(id.to_string()),
    )
    .await?;
    let user = db::users::find_by_id(&mut tx, id)
        .await?
        .ok_or(ApiError::NotFound)?;
    tx.commit().await?;
    Ok((user, secret))
}

/// Every link between a patient and a therapist or caregiver (admins, who manage them).
pub async fn links(conn: &mut AnyConnection, caller: &User) -> Result<Vec<StaffLink>> {
    require_role(caller, Role::Admin)?;
    audit::record(
        conn,
        Actor::User(caller.id),
        Action::List,
        None,
        Entity::PatientStaff,
        None,
    )
    .await?;
    Ok(db::patients::list_all_links(conn).await?)
}

/// Creates a personal API token for a user; returns it with its record (the only time the
/// token is shown).
pub async fn issue_token(conn: &mut AnyConnection, user: UserId, name: &str) -> Result<NewToken> {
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
pub async fn tokens(conn: &mut AnyConnection, caller: &User) -> Result<Vec<ApiToken>> {
    Ok(db::tokens::list_for_user(conn, caller.id).await?)
}

/// Revokes one of the caller's tokens (404 when there is no such live token).
pub async fn revoke_token(conn: &mut AnyConnection, caller: &User, id: TokenId) -> Result<()> {
    if db::tokens::revoke(conn, caller.id, id).await? {
        Ok(())
    } else {
        Err(ApiError::NotFound)
    }
}

#[cfg(test)]
mod tests {
    use super::check_new_password;

    #[test]
    fn a_long_varied_password_is_accepted() {
        assert!(check_new_password("nina", "correct horse battery").is_ok());
    }

    #[test]
    fn short_repetitive_or_username_passwords_are_refused() {
        for bad in [
            "short1!",
            "aaaaaaaaaaaaaaaa",
            "abababababab",
            "my-NINA-password",
            "tab\there-password",
        ] {
            assert!(check_new_password("nina", bad).is_err(), "{bad}");
        }
        assert!(check_new_password("nina", &"abcdef".repeat(22)).is_err());
    }
}
