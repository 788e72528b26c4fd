//! Browser sessions behind the login cookie.
use sqlx::AnyConnection;

use crate::domain::UserId;

use super::users::User;

pub async fn insert(
    conn: &mut AnyConnection,
    token_hash: &str,
    user_id: UserId,
    csrf_token: &str,
    expires_at: &str,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO web_sessions (token_hash, user_id, csrf_token, created_at, expires_at) \
         VALUES ($1, $2, $3, $4, $5)",
    )
    .bind(token_hash)
    .bind(user_id)
    .bind(csrf_token)
    .bind(super::now())
    .bind(expires_at)
    .execute(conn)
    .await?;
    Ok(())
}

/// The user and CSRF token of a live session.
pub async fn find(
    conn: &mut AnyConnection,
    token_hash: &str,
) -> sqlx::Result<Option<(User, String)>> {
    #[derive(sqlx::FromRow)]
    struct Row {
        #[sqlx(flatten)]
        user: User,
        csrf_token: String,
    }
    let row: Option<Row> = sqlx::query_as(
        "SELECT u.id, u.username, u.display_name, u.role, u.password_hash, \
         CAST(u.disabled AS INTEGER) AS disabled, u.created_at, \
         CAST(u.must_change_password AS INTEGER) AS must_change_password, s.csrf_token \
         FROM web_sessions s JOIN users u ON u.id = s.user_id \
         WHERE s.token_hash = $1 AND s.expires_at > $2 AND NOT u.disabled",
    )
    .bind(token_hash)
    .bind(super::now())
    .fetch_optional(conn)
    .await?;
    Ok(row.map(|r| (r.user, r.csrf_token)))
}

pub async fn delete(conn: &mut AnyConnection, token_hash: &str) -> sqlx::Result<()> {
    sqlx::query("DELETE FROM web_sessions WHERE token_hash = $1 OR expires_at <= $2")
        .bind(token_hash)
        .bind(super::now())
        .execute(conn)
        .await?;
    Ok(())
}

/// Ends every browser session of the user but the one holding the CSRF token `keep` (each
/// session has its own): a password change signs out everywhere else.
pub async fn delete_others_of_user(
    conn: &mut AnyConnection,
    user_id: UserId,
    keep: &str,
) -> sqlx::Result<()> {
    sqlx::query("DELETE FROM web_sessions WHERE user_id = $1 AND csrf_token <> $2")
        .bind(user_id)
        .bind(keep)
        .execute(conn)
        .await?;
    Ok(())
}

/// Ends every browser session of the user (when they are disabled).
pub async fn delete_for_user(conn: &mut AnyConnection, user_id: UserId) -> sqlx::Result<()> {
    sqlx::query("DELETE FROM web_sessions WHERE user_id = $1")
        .bind(user_id)
        .execute(conn)
        .await?;
    Ok(())
}
