//! What each cross-cutting layer of [`super::app`] costs a request (issue 14): `/healthz`
//! through the layers added one at a time from the inside out, in process (no sockets), under
//! the server's own log filter writing to nowhere, so a layer's row is its own cost. A
//! measurement, not a check (no timing assertions): run
//! `cargo test --release -p server layer_cost -- --ignored --nocapture`.
use std::time::Instant;

use axum::body::Body;
use axum::routing::get;
use tower::ServiceExt;
use tracing_subscriber::EnvFilter;

use super::*;
use crate::config::Config;

type Wrap = Box<dyn Fn(Router, &AppState) -> Router>;

/// The layers of `app`, innermost first, as `app` applies them.
fn layers() -> Vec<(&'static str, Wrap)> {
    let timeout = Duration::from_secs(30);
    vec![
        (
            "recorder::track (route layer)",
            Box::new(|r: Router, _: &AppState| {
                r.route_layer(middleware::from_fn(crate::ops::recorder::track))
            }),
        ),
        (
            "TimeoutLayer",
            Box::new(move |r: Router, _: &AppState| {
                r.layer(TimeoutLayer::with_status_code(
                    StatusCode::REQUEST_TIMEOUT,
                    timeout,
                ))
            }),
        ),
        (
            "DefaultBodyLimit",
            Box::new(|r: Router, _: &AppState| r.layer(DefaultBodyLimit::max(1 << 20))),
        ),
        (
            "CatchPanicLayer",
            Box::new(|r: Router, _: &AppState| r.layer(CatchPanicLayer::custom(panic_response))),
        ),
        (
            "edge (head, errors, navigation, headers)",
            Box::new(|r: Router, s: &AppState| {
                r.layer(middleware::from_fn_with_state(s.clone(), edge))
            }),
        ),
        (
            "request_id::propagate_layer",
            Box::new(|r: Router, _: &AppState| r.layer(crate::ops::request_id::propagate_layer())),
        ),
        (
            "request_id::trace_layer",
            Box::new(|r: Router, _: &AppState| r.layer(crate::ops::request_id::trace_layer())),
        ),
        (
            "request_id::scope_layer",
            Box::new(|r: Router, _: &AppState| r.layer(crate::ops::request_id::scope_layer())),
        ),
        (
            "request_id::set_layer",
            Box::new(|r: Router, _: &AppState| r.layer(crate::ops::request_id::set_layer())),
        ),
        (
            "request_id::drop_unfit",
            Box::new(|r: Router, _: &AppState| r.layer(crate::ops::request_id::drop_unfit_layer())),
        ),
    ]
}

/// Mean nanoseconds per `/healthz` request through `router`.
async fn per_request(router: &Router, n: u32) -> f64 {
    let request = || {
        Request::builder()
            .uri("/healthz")
            .header(header::HOST, "127.0.0.1:8080")
            .body(Body::empty())
            .expect("request")
    };
    for _ in 0..n / 10 {
        let r = router.clone().oneshot(request()).await.expect("answer");
        assert_eq!(r.status(), StatusCode::OK);
    }
    let start = Instant::now();
    for _ in 0..n {
        let r = router.clone().oneshot(request()).await.expect("answer");
        let _ = axum::body::to_bytes(r.into_body(), 1 << 10).await;
    }
    start.elapsed().as_nanos() as f64 / f64::from(n)
}

#[tokio::test]
#[ignore = "a measurement: run with --release -- --ignored --nocapture"]
async fn layer_cost() {
    // The server's own filter (main.rs), formatting every enabled line and writing it nowhere.
    let subscriber = tracing_subscriber::fmt()
        .with_env_filter(EnvFilter::new("info,sqlx=warn,tower_http=info"))
        .with_writer(std::io::sink)
        .finish();
    let _logs = tracing::subscriber::set_default(subscriber);
    let dir = tempfile_dir();
    let pool = crate::db::connect(&dir.join("robota.db"))
        .await
        .expect("db");
    let state = AppState::new(Config::for_db(dir.join("robota.db")), pool);
    crate::ops::recorder::handle();
    let n = 200_000;
    let mut router: Router = Router::new()
        .route("/healthz", get(crate::ops::health::healthz))
        .with_state(state.clone());
    let bare = per_request(&router, n).await;
    println!(
        "{:<44} {:>10} {:>10}",
        "layer (inside out)", "ns/req", "own ns"
    );
    println!("{:<44} {:>10.0} {:>10}", "route /healthz alone", bare, "");
    let mut last = bare;
    for (name, wrap) in layers() {
        router = wrap(router, &state);
        let t = per_request(&router, n).await;
        println!("{name:<44} {t:>10.0} {:>10.0}", t - last);
        last = t;
    }
    println!("{:<44} {:>10.0} {:>10.0}", "all layers", last, last - bare);
    let _ = std::fs::remove_dir_all(&dir);
}

fn tempfile_dir() -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("robota-layer-cost-{}", uuid::Uuid::new_v4()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}
