//! Connection limits (issue 13, finding 4): a cap on connections served at once, below the file
//! limit, and a header read timeout that also closes idle kept-alive connections; and oversized
//! request heads answered in the error shape (finding 10).
use std::time::{Duration, Instant};

use robota_e2e::{ServerProcess, assert_error, client, spawn_app, spawn_app_with};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// Reads until the server closes the connection; what it sent and how long that took.
async fn read_until_closed(stream: &mut TcpStream, limit: Duration) -> (String, Duration) {
    let start = Instant::now();
    let mut got = Vec::new();
    tokio::time::timeout(limit, stream.read_to_end(&mut got))
        .await
        .expect("the server closes the connection in time")
        .ok();
    (String::from_utf8_lossy(&got).into_owned(), start.elapsed())
}

fn open_descriptors(pid: u32) -> usize {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .expect("the server's descriptors")
        .count()
}

#[tokio::test]
async fn more_half_open_sockets_than_the_cap_leave_healthz_answering() {
    let dir = tempfile::tempdir().unwrap();
    let server = ServerProcess::start(
        &dir.path().join("robota.db"),
        &[
            "--max-connections",
            "4",
            "--header-timeout-s",
            "1",
            "--workers",
            "0",
        ],
    )
    .await;
    let pid = server.pid().expect("running");
    let before = open_descriptors(pid);
    let mut sockets = Vec::new();
    for _ in 0..20 {
        let mut s = TcpStream::connect(("127.0.0.1", server.port))
            .await
            .unwrap();
        s.write_all(b"GET /healthz HTT").await.unwrap();
        sockets.push(s);
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let during = open_descriptors(pid);
    assert!(
        during <= before + 4,
        "at most the cap of connections is open at once: {before} descriptors before, {during} during"
    );
    let start = Instant::now();
    let r = client().get(server.url("/healthz")).send().await.unwrap();
    assert_eq!(r.status(), 200);
    assert!(start.elapsed() < Duration::from_secs(15));
    drop(sockets);
    server.stop().await;
}

#[tokio::test]
async fn a_partial_header_is_closed_after_the_header_timeout() {
    let app = spawn_app_with(|c| c.header_timeout_s = 1).await;
    let mut s = TcpStream::connect(app.base.trim_start_matches("http://"))
        .await
        .unwrap();
    s.write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
        .await
        .unwrap();
    let (_, took) = read_until_closed(&mut s, Duration::from_secs(10)).await;
    assert!(took >= Duration::from_millis(900), "closed early: {took:?}");
}

#[tokio::test]
async fn an_idle_kept_alive_connection_is_closed_after_the_header_timeout() {
    let app = spawn_app_with(|c| c.header_timeout_s = 1).await;
    let mut s = TcpStream::connect(app.base.trim_start_matches("http://"))
        .await
        .unwrap();
    s.write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        .await
        .unwrap();
    let (got, _) = read_until_closed(&mut s, Duration::from_secs(10)).await;
    assert!(got.starts_with("HTTP/1.1 200"), "{got}");
}

#[tokio::test]
async fn a_body_that_stops_coming_loses_its_connection_after_the_idle_timeout() {
    let app = spawn_app_with(|c| c.idle_timeout_s = 1).await;
    let mut s = TcpStream::connect(app.base.trim_start_matches("http://"))
        .await
        .unwrap();
    s.write_all(
        b"POST /api/v1/auth/login HTTP/1.1\r\nHost: 127.0.0.1\r\n\
          Content-Type: application/json\r\nContent-Length: 100\r\n\r\n{\"username\"",
    )
    .await
    .unwrap();
    // Well before the 30 s request timeout would answer 408.
    let (got, took) = read_until_closed(&mut s, Duration::from_secs(10)).await;
    assert!(took >= Duration::from_millis(900), "closed early: {took:?}");
    assert!(!got.contains(" 408 "), "closed by the idle timeout: {got}");
}

#[tokio::test]
async fn a_too_long_uri_and_too_many_headers_answer_the_error_shape() {
    let app = spawn_app().await;
    let long = format!("/api/v1/health?pad={}", "x".repeat(16 * 1024));
    let r = app.client.get(app.url(&long)).send().await.unwrap();
    let body = assert_error(r, 414, None).await;
    assert_eq!(body.error, "uri_too_long");

    let mut many = app.client.get(app.url("/api/v1/health"));
    for i in 0..150 {
        many = many.header(format!("x-pad-{i}"), "y");
    }
    let body = assert_error(many.send().await.unwrap(), 431, None).await;
    assert_eq!(body.error, "headers_too_large");

    let big = app
        .client
        .get(app.url("/api/v1/health"))
        .header("x-pad", "z".repeat(40 * 1024))
        .send()
        .await
        .unwrap();
    assert_error(big, 431, None).await;
}
