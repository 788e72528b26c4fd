//! Staff users.
use sqlx::AnyConnection;

use crate::domain::{Role, Timestamp, UserId};

/// A staff user as stored.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct User {
    pub id: UserId,
    pub username: String,
    pub display_name: String,
    pub role: Role,
    pub password_hash: String,
    #[sqlx(try_from = "super::Flag")]
    pub disabled: bool,
    pub created_at: Timestamp,
    /// The password was shown to someone else (a one-time password): the user must set their
    /// own before anything else.
    #[sqlx(try_from = "super::Flag")]
    pub must_change_password: bool,
}

impl User {
    /// The role.
    pub fn role(&self) -> Role {
        self.role
    }
}

const COLUMNS: &str = "id, username, display_name, role, password_hash, \
     CAST(disabled AS INTEGER) AS disabled, created_at, \
     CAST(must_change_password AS INTEGER) AS must_change_password";

pub async fn insert(
    conn: &mut AnyConnection,
    username: &str,
    display_name: &str,
    role: Role,
    password_hash: &str,
    must_change_password: bool,
) -> sqlx::Result<User> {
    let user = User {
        id: UserId::new(),
        username: username.into(),
        display_name: display_name.into(),
        role,
        password_hash: password_hash.into(),
        disabled: false,
        created_at: super::now(),
        must_change_password,
    };
    sqlx::query(
        "INSERT INTO users (id, username, display_name, role, password_hash, disabled, created_at, \
         must_change_password) VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
    )
    .bind(user.id)
    .bind(&user.username)
    .bind(&user.display_name)
    .bind(user.role)
    .bind(&user.password_hash)
    .bind(user.disabled)
    .bind(user.created_at)
    .bind(user.must_change_password)
    .execute(conn)
    .await?;
    Ok(user)
}

pub async fn find_by_username(
    conn: &mut AnyConnection,
    username: &str,
) -> sqlx::Result<Option<User>> {
    if !super::storable(username) {
        return Ok(None);
    }
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM users WHERE username = $1"
    )))
    .bind(username)
    .fetch_optional(conn)
    .await
}

pub async fn find_by_id(conn: &mut AnyConnection, id: UserId) -> sqlx::Result<Option<User>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM users WHERE id = $1"
    )))
    .bind(id)
    .fetch_optional(conn)
    .await
}

pub async fn list(conn: &mut AnyConnection) -> sqlx::Result<Vec<User>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM users ORDER BY username"
    )))
    .fetch_all(conn)
    .await
}

pub async fn count(conn: &mut AnyConnection) -> sqlx::Result<i64> {
    sqlx::query_scalar("SELECT COUNT(*) FROM users")
        .fetch_one(conn)
        .await
}

pub async fn update(
    conn: &mut AnyConnection,
    id: UserId,
    display_name: Option<&str>,
    disabled: Option<bool>,
) -> sqlx::Result<u64> {
    let done = sqlx::query(
        "UPDATE users SET display_name = COALESCE($1, display_name), \
         disabled = COALESCE($2, disabled) WHERE id = $3",
    )
    .bind(display_name)
    .bind(disabled)
    .bind(id)
    .execute(conn)
    .await?;
    Ok(done.rows_affected())
}

/// Stores the user's own new password, which is no longer one anyone else was shown.
pub async fn set_password_hash(
    conn: &mut AnyConnection,
    id: UserId,
    password_hash: &str,
) -> sqlx::Result<()> {
    sqlx::query("UPDATE users SET password_hash = $1, must_change_password = FALSE WHERE id = $2")
        .bind(password_hash)
        .bind(id)
        .execute(conn)
        .await?;
    Ok(())
}

/// Stores a one-time password an admin was shown: the user must replace it at sign-in.
pub async fn set_one_time_password(
    conn: &mut AnyConnection,
    id: UserId,
    password_hash: &str,
) -> sqlx::Result<u64> {
    let done = sqlx::query(
        "UPDATE users SET password_hash = $1, must_change_password = TRUE WHERE id = $2",
    )
    .bind(password_hash)
    .bind(id)
    .execute(conn)
    .await?;
    Ok(done.rows_affected())
}
