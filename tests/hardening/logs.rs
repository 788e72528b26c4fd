//! No secret reaches the logs: the real server binary at `ROBOTA_LOG=trace` (every target, every
//! level) serves logins, tokens, robot uploads and page sessions, and its whole stderr is
//! searched for every password, token, cookie and CSRF value that went over the wire.
use std::process::Stdio;
use std::time::Duration;

use serde_json::{Value, json};
use tokio::io::{AsyncBufReadExt, BufReader};

async fn admin_command(db: &std::path::Path, args: &[&str]) -> String {
    let out = tokio::process::Command::new(robota_e2e::server_binary())
        .arg("--db")
        .arg(db)
        .args(args)
        .env("ROBOTA_LOG", "trace")
        .output()
        .await
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    format!("{}\u{0}{stderr}", String::from_utf8_lossy(&out.stdout))
}

fn after(text: &str, marker: &str) -> String {
    let at = text
        .find(marker)
        .unwrap_or_else(|| panic!("{marker} in {text}"))
        + marker.len();
    text[at..].split_whitespace().next().unwrap().to_string()
}

#[tokio::test]
async fn passwords_tokens_and_cookies_never_appear_in_the_logs() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("robota.db");
    let mut logs = String::new();
    let mut secrets: Vec<String> = Vec::new();

    for (name, role) in [("alice", "admin"), ("tom", "therapist")] {
        let out = admin_command(&db, &["create-user", "--username", name, "--role", role]).await;
        let (stdout, stderr) = out.split_once('\u{0}').unwrap();
        secrets.push(after(stdout, "one-time password: "));
        logs.push_str(stderr);
    }
    let out = admin_command(&db, &["create-token", "--username", "alice"]).await;
    let (stdout, stderr) = out.split_once('\u{0}').unwrap();
    let admin_token = stdout.trim().to_string();
    secrets.push(admin_token.clone());
    logs.push_str(stderr);

    let mut child = tokio::process::Command::new(robota_e2e::server_binary())
        .arg("--db")
        .arg(&db)
        .args(["--listen", "127.0.0.1:0"])
        .env("ROBOTA_LOG", "trace")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let collected = tokio::spawn(async move {
        let mut all = String::new();
        let mut lines = BufReader::new(stderr).lines();
        while let Ok(Some(l)) = lines.next_line().await {
            all.push_str(&l);
            all.push('\n');
        }
        all
    });
    let mut out = BufReader::new(child.stdout.take().unwrap()).lines();
    let base = loop {
        let line = tokio::time::timeout(Duration::from_secs(60), out.next_line())
            .await
            .unwrap()
            .unwrap()
            .expect("server exited");
        if let Some(url) = line.strip_prefix("listening on ") {
            break url.trim().to_string();
        }
    };
    tokio::spawn(async move { while let Ok(Some(_)) = out.next_line().await {} });
    let http = robota_e2e::client();
    let url = |p: &str| format!("{base}{p}");

    // API login (right and wrong password), token use, a token created over the API.
    let tom_password = secrets[1].clone();
    let r: Value = http
        .post(url("/api/v1/auth/login"))
        .json(&json!({ "username": "tom", "password": tom_password }))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let tom_token = r["token"].as_str().expect("login token").to_string();
    secrets.push(tom_token.clone());
    let wrong = "Wrong-Password-Guess-42";
    secrets.push(wrong.into());
    http.post(url("/api/v1/auth/login"))
        .json(&json!({ "username": "tom", "password": wrong }))
        .send()
        .await
        .unwrap();
    let bogus = "stf_bogus-token-that-does-not-exist-0000";
    secrets.push(bogus.into());
    http.get(url("/api/v1/me"))
        .bearer_auth(bogus)
        .send()
        .await
        .unwrap();
    let t: Value = http
        .post(url("/api/v1/tokens"))
        .bearer_auth(&tom_token)
        .json(&json!({ "name": "laptop" }))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    secrets.push(t["token"].as_str().unwrap().to_string());

    // A patient, a goal, a robot and its upload.
    let p: Value = http
        .post(url("/api/v1/patients"))
        .bearer_auth(&tom_token)
        .json(&json!({ "display_name": "P" }))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let pid = p["id"].as_str().unwrap().to_string();
    let g: Value = http
        .post(url(&format!("/api/v1/patients/{pid}/goals")))
        .bearer_auth(&tom_token)
        .json(&json!({ "advice_set": "pelvic_tilt" }))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let robot: Value = http
        .post(url(&format!("/api/v1/patients/{pid}/robots")))
        .bearer_auth(&admin_token)
        .json(&json!({ "name": "r" }))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let robot_token = robot["token"].as_str().expect("robot token").to_string();
    secrets.push(robot_token.clone());
    let log = robota_e2e::session_log(g["id"].as_str().unwrap());
    let s = http
        .post(url("/api/v1/robot/sessions"))
        .bearer_auth(&robot_token)
        .json(&log)
        .send()
        .await
        .unwrap()
        .status();
    assert_eq!(s, 201);
    http.get(url("/api/v1/robot/plan"))
        .bearer_auth(&robot_token)
        .send()
        .await
        .unwrap();

    // A page session: the login form's CSRF token, the session cookie, the form CSRF token.
    let browser = reqwest::Client::builder()
        .cookie_store(true)
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    let page = browser
        .get(url("/login"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let key = "name=\"csrf\" value=\"";
    let csrf = page[page.find(key).unwrap() + key.len()..]
        .split('"')
        .next()
        .unwrap()
        .to_string();
    secrets.push(csrf.clone());
    let r = browser
        .post(url("/login"))
        .form(&[
            ("username", "tom"),
            ("password", tom_password.as_str()),
            ("csrf", csrf.as_str()),
        ])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
    for c in r.headers().get_all("set-cookie") {
        let v = c.to_str().unwrap().split(';').next().unwrap();
        if let Some((_, value)) = v.split_once('=')
            && value.len() > 8
        {
            secrets.push(value.to_string());
        }
    }
    let page = browser
        .get(url("/patients"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    if let Some(at) = page.find(key) {
        secrets.push(
            page[at + key.len()..]
                .split('"')
                .next()
                .unwrap()
                .to_string(),
        );
    }

    #[cfg(unix)]
    {
        let _ = std::process::Command::new("kill")
            .arg(child.id().unwrap().to_string())
            .status();
    }
    let _ = tokio::time::timeout(Duration::from_secs(10), child.wait()).await;
    let _ = child.kill().await;
    logs.push_str(&collected.await.unwrap());

    assert!(
        logs.lines().count() > 50,
        "trace logging produced only {} lines",
        logs.lines().count()
    );
    assert!(
        logs.contains("request_id="),
        "request spans carry the request id"
    );
    assert!(secrets.len() >= 9, "{} secrets", secrets.len());
    for secret in &secrets {
        assert!(!secret.is_empty());
        if let Some(line) = logs.lines().find(|l| l.contains(secret.as_str())) {
            panic!(
                "a secret ({}…) is in the log: {line}",
                &secret[..4.min(secret.len())]
            );
        }
    }
    eprintln!(
        "searched {} log lines for {} secrets: none found",
        logs.lines().count(),
        secrets.len()
    );
}
