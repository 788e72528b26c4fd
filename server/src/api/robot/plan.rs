//! `GET /robot/plan` (strong ETag, `If-None-Match` → 304) and `POST /robot/rank`.
use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use protocol::{RankRequest, RankResponse};

use crate::auth::RobotAuth;
use crate::error::Result;
use crate::export::btcpp;
use crate::extract::ApiJson;
use crate::service::plan::{self as service, TreePoll};
use crate::state::AppState;

/// Whether an `If-None-Match` header names this ETag (or is `*`). `If-None-Match` uses the weak
/// comparison (RFC 9110 §13.1.2): `W/"x"` matches `"x"`, so a cache that weakened the tag still
/// gets its 304.
fn matches(headers: &HeaderMap, etag: &str) -> bool {
    fn opaque(t: &str) -> &str {
        t.strip_prefix("W/").unwrap_or(t)
    }
    let ours = opaque(etag);
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(str::trim)
        .any(|t| t == "*" || opaque(t) == ours)
}

/// The robot's plan. Answers 304 with the same ETag when the robot already has it. With
/// `Accept: application/xml`, the plan's execution graph as a BehaviorTree.CPP v4 tree (its own
/// ETag; 409 without an active goal).
#[utoipa::path(get, path = "/api/v1/robot/plan", tag = "robot",
    responses((status = 200, description = "protocol::Plan, with a strong ETag; with `Accept: application/xml`, the execution graph as a BehaviorTree.CPP v4 XML tree"), (status = 304), (status = 401), (status = 409, description = "XML asked for, but no active goal today")))]
pub async fn get_plan(
    State(state): State<AppState>,
    RobotAuth(robot): RobotAuth,
    headers: HeaderMap,
) -> Result<Response> {
    if crate::api::negotiate::prefers(&headers, &[btcpp::MEDIA_TYPE, "text/xml"]) {
        // Content negotiation: the same poll, the graph as a BehaviorTree.CPP tree.
        let poll =
            service::poll_tree(&state.db, &state.caches, &robot, |e| matches(&headers, e)).await?;
        let etag = |e: &str| HeaderValue::from_str(e).map_err(anyhow::Error::from);
        let vary = (header::VARY, HeaderValue::from_static("accept"));
        return Ok(match poll {
            TreePoll::NotModified { etag: e } => {
                (StatusCode::NOT_MODIFIED, [(header::ETAG, etag(&e)?), vary]).into_response()
            }
            TreePoll::Tree { etag: e, xml } => (
                [
                    (header::ETAG, etag(&e)?),
                    (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
                    (
                        header::CONTENT_TYPE,
                        HeaderValue::from_static(btcpp::MEDIA_TYPE),
                    ),
                    vary,
                ],
                xml,
            )
                .into_response(),
        });
    }
    let (served, send) =
        service::poll(&state.db, &state.caches, &robot, |e| matches(&headers, e)).await?;
    let etag = (header::ETAG, served.etag_header.clone());
    if !send {
        return Ok((StatusCode::NOT_MODIFIED, [etag]).into_response());
    }
    // The bytes `ApiJson` wrote when the plan was computed, with its headers.
    Ok((
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/json"),
            ),
            etag,
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
            // Negotiated: the XML tree is another representation of this URL.
            (header::VARY, HeaderValue::from_static("accept")),
        ],
        served.body.clone(),
    )
        .into_response())
}

/// The ranking for a session state under the current plan's goal and model.
#[utoipa::path(post, path = "/api/v1/robot/rank", tag = "robot",
    responses((status = 200, description = "protocol::RankResponse"), (status = 409, description = "no active goal"), (status = 422)))]
pub async fn post_rank(
    State(state): State<AppState>,
    RobotAuth(robot): RobotAuth,
    ApiJson(req): ApiJson<RankRequest>,
) -> Result<ApiJson<RankResponse>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(service::rank(&mut conn, &robot, &req).await?))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(value: &str) -> HeaderMap {
        let mut h = HeaderMap::new();
        h.insert(header::IF_NONE_MATCH, HeaderValue::from_str(value).unwrap());
        h
    }

    #[test]
    fn the_same_tag_strong_or_weak_matches() {
        assert!(matches(&with("\"p7\""), "\"p7\""));
        assert!(matches(&with("W/\"p7\""), "\"p7\""));
        assert!(matches(&with("\"a\", W/\"p7\""), "\"p7\""));
        assert!(matches(&with("*"), "\"p7\""));
    }

    #[test]
    fn another_tag_or_no_header_does_not_match() {
        assert!(!matches(&with("W/\"p8\""), "\"p7\""));
        assert!(!matches(&with("p7"), "\"p7\""));
        assert!(!matches(&HeaderMap::new(), "\"p7\""));
    }
}
