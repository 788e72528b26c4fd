//! The in-process Prometheus recorder: request counts and latencies by route *template*
//! (`MatchedPath`, never raw ids) and inference job durations. [`super::metrics`] renders it.
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use axum::extract::{MatchedPath, Request};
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
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|m| m.as_str().to_string())
        .unwrap_or_else(|| "unmatched".into());
    let method = req.method().as_str().to_string();
    let start = Instant::now();
    let response = next.run(req).await;
    let status = response.status().as_u16().to_string();
    let elapsed = start.elapsed().as_secs_f64();
    metrics::counter!("robota_http_requests_total",
        "method" => method.clone(), "route" => route.clone(), "status" => status)
    .increment(1);
    metrics::histogram!("robota_http_request_duration_seconds",
        "method" => method, "route" => route)
    .record(elapsed);
    response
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
