//! Latency of a session upload (p50/p90 over many uploads). Ignored by default; run with
//! `cargo test -p robota-e2e --release --test api -- --ignored --nocapture upload_latency`.
use std::time::Instant;

use robota_e2e::{session_log, spawn_app};

#[tokio::test]
#[ignore]
async fn upload_latency() {
    let app = spawn_app().await;
    let n = 300;
    let mut times = Vec::with_capacity(n);
    for _ in 0..n {
        let log = session_log(&app.a.goal_id);
        let t = Instant::now();
        let r = app.upload(&app.a.robot.token, &log).await;
        times.push(t.elapsed());
        assert_eq!(r.status(), 201);
    }
    times.sort();
    println!(
        "session upload over {n}: p50 {:?}, p90 {:?}, max {:?}",
        times[n / 2],
        times[n * 9 / 10],
        times[n - 1]
    );
}
