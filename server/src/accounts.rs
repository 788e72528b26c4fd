//! Creating staff accounts and tokens: shared by the admin API, the CLI, the demo seed and tests.
use sqlx::SqliteConnection;

use crate::auth::{password, token};
use crate::db;
use crate::db::users::User;
use crate::domain::{Role, Username};
use crate::error::{ApiError, Result};

/// Creates a user with a random password; returns the user and the password (shown once).
pub async fn create_user(
    conn: &mut SqliteConnection,
    username: &str,
    display_name: Option<&str>,
    role: Role,
) -> Result<(User, String)> {
    let username = Username::parse(username).map_err(|m| ApiError::invalid("username", m))?;
    let display = display_name.unwrap_or(username.as_str()).trim().to_string();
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

/// Creates a personal API token for a user; returns the token (shown once).
pub async fn create_token(
    conn: &mut SqliteConnection,
    user_id: &str,
    name: &str,
) -> Result<String> {
    let secret = token::generate(token::STAFF_PREFIX);
    db::tokens::insert(conn, user_id, name, &token::hash(&secret)).await?;
    Ok(secret)
}

/// Registers a robot to a patient; returns the robot and its token (shown once).
pub async fn register_robot(
    conn: &mut SqliteConnection,
    patient_id: &str,
    name: &str,
) -> Result<(db::robots::Robot, String)> {
    let name = name.trim();
    if name.is_empty() || name.len() > 100 {
        return Err(ApiError::invalid(
            "name",
            "robot name must be 1-100 characters",
        ));
    }
    let secret = token::generate(token::ROBOT_PREFIX);
    let robot = db::robots::insert(conn, patient_id, name, &token::hash(&secret)).await?;
    Ok((robot, secret))
}
