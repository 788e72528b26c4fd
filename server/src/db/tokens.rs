//! Personal API tokens of staff users (stored as SHA-256 hashes).
use sqlx::AnyConnection;

use super::users::User;
use crate::domain::{Timestamp, TokenId, UserId};

/// A token's record (never the token itself).
#[derive(Debug, Clone, sqlx::FromRow, serde::Serialize, utoipa::ToSchema)]
pub struct ApiToken {
    pub id: TokenId,
    pub user_id: UserId,
    pub name: String,
    pub created_at: Timestamp,
    pub last_used_at: Option<Timestamp>,
    pub revoked_at: Option<Timestamp>,
}

pub async fn insert(
    conn: &mut AnyConnection,
    user_id: UserId,
    name: &str,
    token_hash: &str,
) -> sqlx::Result<ApiToken> {
    let token = ApiToken {
        id: TokenId::new(),
        user_id,
        name: name.into(),
        created_at: super::now(),
        last_used_at: None,
        revoked_at: None,
    };
    sqlx::query(
        "INSERT INTO api_tokens (id, user_id, name, token_hash, created_at) VALUES ($1, $2, $3, $4, $5)",
    )
    .bind(token.id)
    .bind(token.user_id)
    .bind(&token.name)
    .bind(token_hash)
    .bind(token.created_at)
    .execute(conn)
    .await?;
    Ok(token)
}

/// A live token's owner and when the token was last marked used.
#[derive(sqlx::FromRow)]
struct Holder {
    #[sqlx(flatten)]
    user: User,
    last_used_at: Option<Timestamp>,
}

/// The enabled user owning a live token, marking the token used when its mark is older than
/// [`super::robots::SEEN_REFRESH`] (as a robot's "seen"). A read first: a script calling the
/// API many times a second writes once per 30 s, not once per request, so it does not queue
/// on SQLite's single write lock; the token list shows when a token was used to the minute.
pub async fn authenticate(
    conn: &mut AnyConnection,
    token_hash: &str,
) -> sqlx::Result<Option<User>> {
    let found: Option<Holder> = sqlx::query_as(
        "SELECT u.id, u.username, u.display_name, u.role, u.password_hash, \
         CAST(u.disabled AS INTEGER) AS disabled, u.created_at, \
         CAST(u.must_change_password AS INTEGER) AS must_change_password, t.last_used_at \
         FROM api_tokens t JOIN users u ON u.id = t.user_id \
         WHERE t.token_hash = $1 AND t.revoked_at IS NULL AND NOT u.disabled",
    )
    .bind(token_hash)
    .fetch_optional(&mut *conn)
    .await?;
    let Some(holder) = found else {
        return Ok(None);
    };
    let now = time::OffsetDateTime::now_utc();
    if super::robots::seen_is_stale(holder.last_used_at, now) {
        sqlx::query("UPDATE api_tokens SET last_used_at = $1 WHERE token_hash = $2")
            .bind(Timestamp(now))
            .bind(token_hash)
            .execute(conn)
            .await?;
    }
    Ok(Some(holder.user))
}

pub async fn list_for_user(
    conn: &mut AnyConnection,
    user_id: UserId,
) -> sqlx::Result<Vec<ApiToken>> {
    sqlx::query_as(
        "SELECT id, user_id, name, created_at, last_used_at, revoked_at FROM api_tokens \
         WHERE user_id = $1 ORDER BY created_at",
    )
    .bind(user_id)
    .fetch_all(conn)
    .await
}

/// Revokes one of the user's tokens; false when there is no such live token.
pub async fn revoke(conn: &mut AnyConnection, user_id: UserId, id: TokenId) -> sqlx::Result<bool> {
    let done = sqlx::query(
        "UPDATE api_tokens SET revoked_at = $1 WHERE id = $2 AND user_id = $3 AND revoked_at IS NULL",
    )
    .bind(super::now())
    .bind(id)
    .bind(user_id)
    .execute(conn)
    .await?;
    Ok(done.rows_affected() == 1)
}

/// Revokes every live token of the user (when they are disabled); returns how many.
pub async fn revoke_all_for_user(conn: &mut AnyConnection, user_id: UserId) -> sqlx::Result<u64> {
    let done = sqlx::query(
        "UPDATE api_tokens SET revoked_at = $1 WHERE user_id = $2 AND revoked_at IS NULL",
    )
    .bind(super::now())
    .bind(user_id)
    .execute(conn)
    .await?;
    Ok(done.rows_affected())
}
