//! The yardstick of `scripts/bench-plan.sh`: a bare axum route that serves a fixed plan body
//! with its ETag (304 when `If-None-Match` names it) and no middleware, database or
//! authentication, so the script can tell how close the real `GET /api/v1/robot/plan` gets to
//! what axum alone does on this machine in the same run.
//!
//! `cargo run --release -p server --example bare_plan -- ADDR BODY_FILE ETAG`
use axum::body::Bytes;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let (Some(addr), Some(file), Some(etag)) = (args.next(), args.next(), args.next()) else {
        anyhow::bail!("usage: bare_plan ADDR BODY_FILE ETAG");
    };
    let body = Bytes::from(std::fs::read(&file)?);
    let etag = HeaderValue::from_str(&etag)?;
    let app = axum::Router::new().route(
        "/api/v1/robot/plan",
        axum::routing::get(move |headers: HeaderMap| async move { plan(&headers, &body, &etag) }),
    );
    let listener = tokio::net::TcpListener::bind(&addr).await?;
    axum::serve(listener, app).await?;
    Ok(())
}

/// The server's plan response: the same headers, body and 304 rule (an exact tag match here).
fn plan(headers: &HeaderMap, body: &Bytes, etag: &HeaderValue) -> Response {
    let etag_header = (header::ETAG, etag.clone());
    if headers.get(header::IF_NONE_MATCH) == Some(etag) {
        return (StatusCode::NOT_MODIFIED, [etag_header]).into_response();
    }
    (
        [
            etag_header,
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
            (header::VARY, HeaderValue::from_static("accept")),
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/json"),
            ),
            (
                header::X_CONTENT_TYPE_OPTIONS,
                HeaderValue::from_static("nosniff"),
            ),
        ],
        body.clone(),
    )
        .into_response()
}
