//! The in-process Prometheus recorder: request counts and latencies by route *template*
//! (`MatchedPath`, never raw ids) and inference job durations. [`super::metrics`] renders it.
use std::collections::HashMap;
use std::sync::{LazyLock, OnceLock, RwLock};
use std::time::{Duration, Instant};

use axum::extract::{MatchedPath, Request};
use axum::http::Method;
use axum::middleware::Next;
use axum::response::Response;
use metrics_exporter_prometheus::{PrometheusBuilder, PrometheusHandle};

/// Latency buckets in seconds: 1 ms to 30 s (the request time limit).
const BUCKETS: &[f64] = &[
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0,
];
/// Inference jobs take seconds to minutes.
const JOB_BUCKETS: &[f64] = &[
    0.1, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 600.0,
];

/// The process-wide recorder's handle, installed on first use. (The `metrics` facade has one
/// global recorder; several in-process test servers share it.)
pub fn handle() -> &'static PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE.get_or_init(|| {
        let recorder = PrometheusBuilder::new()
            .set_buckets(BUCKETS)
            .and_then(|b| {
                b.set_buckets_for_metric(
                    metrics_exporter_prometheus::Matcher::Full(
                        "robota_inference_job_duration_seconds".into(),
                    ),
                    JOB_BUCKETS,
                )
            })
            .expect("bucket lists are non-empty")
            .build_recorder();
        let handle = recorder.handle();
        // Fails only if another recorder was installed first; then ours just stays empty.
        let _ = metrics::set_global_recorder(recorder);
        // Exported from the start (at 0), so an alert can watch it before the first panic.
        metrics::counter!("robota_http_panics_total").increment(0);
        if let Ok(rt) = tokio::runtime::Handle::try_current() {
            let h = handle.clone();
            // Drains histogram samples into their buckets now and then, not only at scrape.
            rt.spawn(async move {
                loop {
                    tokio::time::sleep(Duration::from_secs(5)).await;
                    h.run_upkeep();
                }
            });
        }
        handle
    })
}

/// Route-layer middleware: counts and times every routed request by its route template.
pub async fn track(req: Request, next: Next) -> Response {
    let route = req.extensions().get::<MatchedPath>().cloned();
    let method = req.method().clone();
    let start = Instant::now();
    let response = next.run(req).await;
    let elapsed = start.elapsed().as_secs_f64();
    let route = route.as_ref().map_or("unmatched", MatchedPath::as_str);
    let (requests, duration) = route_metrics(route, &method, response.status().as_u16());
    requests.increment(1);
    duration.record(elapsed);
    response
}

/// The request counter and duration histogram of a route, method and status.
type RouteMetrics = (metrics::Counter, metrics::Histogram);
/// Each route's metrics by method and status.
type ByRoute = HashMap<String, Vec<(Method, u16, RouteMetrics)>>;

/// The metrics of each (route, method, status) seen, registered once: looking a labelled metric
/// up in the registry built its key (three owned label strings) on every request (issue 14).
static ROUTES: LazyLock<RwLock<ByRoute>> = LazyLock::new(Default::default);

fn route_metrics(route: &str, method: &Method, status: u16) -> RouteMetrics {
    let known = ROUTES.read().unwrap_or_else(|e| e.into_inner());
    let found = known.get(route).and_then(|seen| {
        seen.iter()
            .find(|(m, s, _)| m == method && *s == status)
            .map(|(_, _, metrics)| metrics.clone())
    });
    drop(known);
    if let Some(metrics) = found {
        return metrics;
    }
    let (m, r) = (method.as_str().to_string(), route.to_string());
    let metrics = (
        metrics::counter!("robota_http_requests_total",
            "method" => m.clone(), "route" => r.clone(), "status" => status.to_string()),
        metrics::histogram!("robota_http_request_duration_seconds",
            "method" => m, "route" => r),
    );
    ROUTES
        .write()
        .unwrap_or_else(|e| e.into_inner())
        .entry(route.to_string())
        .or_default()
        .push((method.clone(), status, metrics.clone()));
    metrics
}

/// Counts a request whose handler panicked (answered 500 by the catch-panic layer).
pub fn handler_panicked() {
    metrics::counter!("robota_http_panics_total").increment(1);
}

/// Records a finished inference job (`outcome`: `current`, `kept_previous` or `failed`).
pub fn job_finished(outcome: &'static str, took: Duration) {
    metrics::histogram!("robota_inference_job_duration_seconds", "outcome" => outcome)
        .record(took.as_secs_f64());
    metrics::counter!("robota_inference_jobs_finished_total", "outcome" => outcome).increment(1);
}
