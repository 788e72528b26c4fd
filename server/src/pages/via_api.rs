//! How pages reach patient data: through the JSON API's own handlers, called in-process with
//! the signed-in page user as the caller. A page therefore authorises, validates and audits
//! exactly as the API does (same functions, same audit rows) and cannot drift from it.
use axum::extract::{Path, State};

use super::PageError;
use crate::auth::Staff;
use crate::auth::access::{self, PatientAction};
use crate::auth::web::PageUser;
use crate::error::ApiError;
use crate::extract::ApiJson;
use crate::state::AppState;

/// The page user as an API caller.
pub fn staff(user: &PageUser) -> Staff {
    Staff(user.user.clone())
}

/// The extractors an API handler takes, built for a page call.
pub fn args<P>(state: &AppState, user: &PageUser, path: P) -> (State<AppState>, Staff, Path<P>) {
    (State(state.clone()), staff(user), Path(path))
}

/// The handler's JSON payload, or the page error its API error maps to.
pub fn body<T>(r: Result<ApiJson<T>, ApiError>) -> Result<T, PageError> {
    r.map(|ApiJson(t)| t).map_err(PageError::from)
}

/// 403 unless the form carries the session's CSRF token (checked before anything else runs).
pub fn require_csrf(user: &PageUser, submitted: &str) -> Result<(), PageError> {
    if user.csrf_ok(submitted) {
        Ok(())
    } else {
        Err(PageError::Forbidden)
    }
}

/// Whether the user's role may do `action` to a patient it can see; pages use it only to
/// decide which controls to show; the API handler still decides whether the action happens.
pub fn may(user: &PageUser, action: PatientAction) -> bool {
    access::role_allows(user.user.role(), action)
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
