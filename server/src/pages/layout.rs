//! What every page shares: the signed-in user's navigation bar, form errors beside their
//! fields, the CSRF check, typed path ids, and the opening of a patient's page (one connection,
//! one guard).
use axum::extract::FromRequestParts;
use axum::http::request::Parts;
use serde::de::DeserializeOwned;
use sqlx::Any;
use sqlx::pool::PoolConnection;

use super::PageError;
use crate::auth::web::PageUser;
use crate::domain::PatientId;
use crate::error::ApiError;
use crate::extract::ApiPath;
use crate::service::PatientGuard;
use crate::state::AppState;

/// What the base layout needs to show the signed-in user.
pub struct Nav {
    pub display_name: String,
    pub role: String,
    pub csrf: String,
}

impl From<&PageUser> for Nav {
    fn from(u: &PageUser) -> Self {
        Nav {
            display_name: u.user.display_name.clone(),
            role: u.user.role.as_str().to_string(),
            csrf: u.csrf.clone(),
        }
    }
}

/// Validation messages by field name.
#[derive(Default)]
pub struct Errors(Vec<(String, String)>);

impl Errors {
    /// The message for `field`, if any.
    pub fn of(&self, field: &str) -> Option<&str> {
        self.0
            .iter()
            .find(|(f, _)| f == field)
            .map(|(_, m)| m.as_str())
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// How many fields are wrong ("correct the marked field" or "fields").
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether `field` is the first wrong one: the field the cursor goes to.
    pub fn is_first(&self, field: &str) -> bool {
        self.0.first().is_some_and(|(f, _)| f == field)
    }

    pub fn add(&mut self, field: &str, message: &str) {
        self.0.push((field.into(), message.into()));
    }
}

impl From<Vec<(String, String)>> for Errors {
    fn from(problems: Vec<(String, String)>) -> Self {
        Errors(problems)
    }
}

/// 403 unless the form carries the session's CSRF token (checked before anything else runs).
pub fn require_csrf(user: &PageUser, submitted: &str) -> Result<(), PageError> {
    if user.csrf_ok(submitted) {
        Ok(())
    } else {
        Err(PageError::Forbidden)
    }
}

/// A validation error as `(field, message)`, to show beside the field; other errors pass on.
pub fn field_error(e: ApiError) -> Result<(String, String), PageError> {
    match e {
        ApiError::Validation {
            message,
            field: Some(field),
        }
        | ApiError::BadRequest {
            message,
            field: Some(field),
        }
        | ApiError::Conflict {
            message,
            field: Some(field),
        } => Ok((field, message)),
        other => Err(PageError::from(other)),
    }
}

/// Typed path ids of a page; a segment that does not parse names no page: the HTML 404.
pub struct PagePath<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned + Send> FromRequestParts<S> for PagePath<T> {
    type Rejection = PageError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, PageError> {
        ApiPath::<T>::from_request_parts(parts, state)
            .await
            .map(|ApiPath(t)| PagePath(t))
            .map_err(PageError::from)
    }
}

/// A connection and the page user's guard for a patient (404 when unknown or not linked).
pub async fn open(
    state: &AppState,
    user: &PageUser,
    patient: PatientId,
) -> Result<(PoolConnection<Any>, PatientGuard), PageError> {
    Ok(PatientGuard::open(&state.db, &user.user, patient).await?)
}
