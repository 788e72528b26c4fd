//! The one error type of the JSON API and how it becomes a `{error, message, field}` response.
use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use protocol::ErrorBody;

/// `Result` with [`ApiError`] as the default error.
pub type Result<T, E = ApiError> = std::result::Result<T, E>;

/// Every way an API request can fail.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// No or invalid credentials.
    #[error("authentication required")]
    Unauthorized,
    /// Authenticated but not allowed.
    #[error("{0}")]
    Forbidden(String),
    /// Does not exist, or the caller may not know it exists.
    #[error("not found")]
    NotFound,
    /// The body could not be parsed (syntax or type error).
    #[error("{message}")]
    BadRequest {
        message: String,
        field: Option<String>,
    },
    /// Parsed, but a value is not acceptable.
    #[error("{message}")]
    Validation {
        message: String,
        field: Option<String>,
    },
    /// Clashes with stored data.
    #[error("{message}")]
    Conflict {
        message: String,
        field: Option<String>,
    },
    /// The body is larger than the configured cap.
    #[error("request body too large")]
    PayloadTooLarge,
    /// The body is not JSON.
    #[error("expected a JSON body (Content-Type: application/json)")]
    UnsupportedMediaType,
    /// The caller signed in with a one-time password and must set their own first.
    #[error(
        "this password was issued once: set your own (sign in again with `new_password`, or POST /api/v1/me/password)"
    )]
    PasswordChangeRequired,
    /// Too many failed logins.
    #[error("too many failed logins; try again later")]
    TooManyRequests,
    /// Anything else: logged, answered "internal error".
    #[error(transparent)]
    Internal(#[from] anyhow::Error),
    #[error(transparent)]
    Sqlx(sqlx::Error),
}

impl From<sqlx::Error> for ApiError {
    /// A text PostgreSQL cannot hold (a NUL byte) that got past the checks is the client's
    /// input, not our failure: 422, and the transaction it was in rolls back. SQLite never
    /// answers this; lookups avoid it (`db::storable`), so the two backends answer alike.
    fn from(e: sqlx::Error) -> Self {
        let unholdable = matches!(
            &e,
            sqlx::Error::Database(d) if d.code().is_some_and(|c| c == "22021" || c == "22P05")
        );
        if unholdable {
            ApiError::Validation {
                message: "text must not contain NUL bytes".into(),
                field: None,
            }
        } else {
            ApiError::Sqlx(e)
        }
    }
}

impl ApiError {
    /// A validation error naming the offending field.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        ApiError::Validation {
            message: message.into(),
            field: Some(field.into()),
        }
    }

    /// A 403 with a reason.
    pub fn forbidden(message: impl Into<String>) -> Self {
        ApiError::Forbidden(message.into())
    }

    /// The HTTP status this error is answered with.
    pub fn status_code(&self) -> StatusCode {
        match self {
            ApiError::Unauthorized => StatusCode::UNAUTHORIZED,
            ApiError::Forbidden(_) | ApiError::PasswordChangeRequired => StatusCode::FORBIDDEN,
            ApiError::NotFound => StatusCode::NOT_FOUND,
            ApiError::BadRequest { .. } => StatusCode::BAD_REQUEST,
            ApiError::Validation { .. } => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::Conflict { .. } => StatusCode::CONFLICT,
            ApiError::PayloadTooLarge => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::UnsupportedMediaType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ApiError::TooManyRequests => StatusCode::TOO_MANY_REQUESTS,
            ApiError::Internal(_) | ApiError::Sqlx(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// The stable machine-readable code.
    pub fn code(&self) -> &'static str {
        match self {
            ApiError::Unauthorized => "unauthorized",
            ApiError::Forbidden(_) => "forbidden",
            ApiError::PasswordChangeRequired => "password_change_required",
            ApiError::NotFound => "not_found",
            ApiError::BadRequest { .. } => "bad_request",
            ApiError::Validation { .. } => "validation",
            ApiError::Conflict { .. } => "conflict",
            ApiError::PayloadTooLarge => "payload_too_large",
            ApiError::UnsupportedMediaType => "unsupported_media_type",
            ApiError::TooManyRequests => "too_many_requests",
            ApiError::Internal(_) | ApiError::Sqlx(_) => "internal",
        }
    }

    /// The body sent to the client; 5xx never carry their cause.
    pub fn body(&self) -> ErrorBody {
        let field = match self {
            ApiError::BadRequest { field, .. }
            | ApiError::Validation { field, .. }
            | ApiError::Conflict { field, .. } => field.clone(),
            ApiError::PasswordChangeRequired => Some("new_password".into()),
            _ => None,
        };
        let message = if self.status_code().is_server_error() {
            "internal error".to_string()
        } else {
            self.to_string()
        };
        ErrorBody {
            error: self.code().to_string(),
            message,
            field,
        }
    }
}

/// A body for a bare status (405, 408, 413 … answered by layers, not handlers).
pub fn body_for_status(status: StatusCode) -> ErrorBody {
    let (code, message) = match status {
        StatusCode::NOT_FOUND => ("not_found", "not found"),
        StatusCode::METHOD_NOT_ALLOWED => ("method_not_allowed", "method not allowed"),
        StatusCode::REQUEST_TIMEOUT => ("timeout", "the request took too long"),
        StatusCode::PAYLOAD_TOO_LARGE => ("payload_too_large", "request body too large"),
        StatusCode::URI_TOO_LONG => ("uri_too_long", "request URI too long"),
        StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE => {
            ("headers_too_large", "request header fields too large")
        }
        StatusCode::UNAUTHORIZED => ("unauthorized", "authentication required"),
        StatusCode::FORBIDDEN => ("forbidden", "forbidden"),
        StatusCode::UNSUPPORTED_MEDIA_TYPE => ("unsupported_media_type", "unsupported media type"),
        StatusCode::TOO_MANY_REQUESTS => ("too_many_requests", "too many requests"),
        s if s.is_server_error() => ("internal", "internal error"),
        _ => ("bad_request", "bad request"),
    };
    ErrorBody {
        error: code.to_string(),
        message: message.to_string(),
        field: None,
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if self.status_code().is_server_error() {
            // The cause goes to the log only; the client learns nothing of internals.
            tracing::error!(request_id = %crate::ops::request_id::current(), error = ?self, "request failed");
        }
        (self.status_code(), Json(self.body())).into_response()
    }
}
