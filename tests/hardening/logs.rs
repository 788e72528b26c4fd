//! No secret reaches the logs: the real server binary at `ROBOTA_LOG=trace` (every target, every
//! level) serves logins, tokens, robot uploads and page sessions, and its whole stderr is
//! searched for every password, token, cookie and CSRF value that went over the wire.
use std::process::Stdio;

use robota_e2e::web::{cookie_client, find_csrf, submit_login};
use robota_e2e::{ServerProcess, run_admin};
use serde_json::{Value, json};
use server::db::Location;
use tokio::io::{AsyncBufReadExt, BufReader};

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
    let db = robota_e2e::testdb::fresh_db(dir.path()).await;
    let mut logs = String::new();
    let mut secrets: Vec<String> = Vec::new();

    for (name, role) in [("alice", "admin"), ("tom", "therapist")] {
        let (stdout, stderr) = run_admin(
            &db,
            &["create-user", "--username", name, "--role", role],
            "trace",
        )
        .await;
        secrets.push(after(&stdout, "one-time password: "));
        logs.push_str(&stderr);
    }
    let (stdout, stderr) = run_admin(&db, &["create-token", "--username", "alice"], "trace").await;
    let admin_token = stdout.trim().to_string();
    secrets.push(admin_token.clone());
    logs.push_str(&stderr);

    let mut server = ServerProcess::command(&db)
        .env("ROBOTA_LOG", "trace")
        .stderr(Stdio::piped())
        .start()
        .await;
    let stderr = server.take_stderr().unwrap();
    let collected = tokio::spawn(async move {
        let mut all = String::new();
        let mut lines = BufReader::new(stderr).lines();
        while let Ok(Some(l)) = lines.next_line().await {
            all.push_str(&l);
            all.push('\n');
        }
        all
    });
    let http = robota_e2e::client();
    let url = |p: &str| server.url(p);

    // API login (right and wrong password), token use, a token created over the API.
    // Both one-time passwords are replaced first: alice's through her token, tom's at sign-in.
    let alice_own = "Kestrel-Over-The-Dunes-17";
    secrets.push(alice_own.into());
    let r = http
        .post(url("/api/v1/me/password"))
        .bearer_auth(&admin_token)
        .json(&json!({ "current": secrets[0], "new": alice_own }))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    let tom_password = secrets[1].clone();
    let tom_own = "Heron-In-The-Reeds-23";
    secrets.push(tom_own.into());
    let r: Value = http
        .post(url("/api/v1/auth/login"))
        .json(&json!({ "username": "tom", "password": tom_password, "new_password": tom_own }))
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
    // A request id too long to keep is replaced, so it reaches neither the log nor the answer.
    let forged = format!("forged-id-{}", "q".repeat(1000));
    let r = http
        .get(url("/healthz"))
        .header("x-request-id", &forged)
        .send()
        .await
        .unwrap();
    assert_ne!(r.headers()["x-request-id"], forged.as_str());
    secrets.push(forged);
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
    let browser = cookie_client();
    let (csrf, r) = submit_login(&browser, &server.base, "tom", tom_own).await;
    secrets.push(csrf);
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
    secrets.extend(find_csrf(&page));

    server.stop().await;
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
    if let Location::Postgres(_) = db {
        // The database password is in the URL the server was given.
        secrets.push(robota_e2e::testdb::cluster().password().to_string());
    }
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

/// `server --db <db> create-user …` at trace level, which must fail; what it printed (stdout
/// and stderr).
async fn refused_create_user(db: &str) -> String {
    let out = tokio::process::Command::new(robota_e2e::server_binary())
        .arg("--db")
        .arg(db)
        .args(["create-user", "--username", "xavier", "--role", "admin"])
        .env("ROBOTA_LOG", "trace")
        .output()
        .await
        .unwrap();
    let printed = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!out.status.success(), "{printed}");
    printed
}

#[tokio::test]
async fn a_postgres_url_password_is_never_printed_even_when_the_connection_fails() {
    let cluster = robota_e2e::testdb::cluster();
    let Location::Postgres(good) = cluster.create_database().await else {
        unreachable!("a cluster database is a PostgreSQL URL")
    };
    // A wrong password: the server must give up with an error naming the server, not the secret.
    let wrong_secret = "Wrong-Secret-Of-The-Tests-42";
    let wrong = good.replace(cluster.password(), wrong_secret);
    let printed = refused_create_user(&wrong).await;
    assert!(
        printed.contains("127.0.0.1"),
        "the error names the server: {printed}"
    );
    assert!(!printed.contains(wrong_secret), "{printed}");
    assert!(!printed.contains(cluster.password()), "{printed}");

    // A URL that does not parse (a port that is no number): refused by name, not quoted.
    let garbled = good.replace(&format!(":{}/", cluster.port()), ":notaport/");
    assert_ne!(garbled, good);
    let printed = refused_create_user(&garbled).await;
    assert!(printed.contains("invalid PostgreSQL URL"), "{printed}");
    assert!(!printed.contains(cluster.password()), "{printed}");

    // The right one, at trace level: serving a request prints no password either.
    let (stdout, stderr) = run_admin(
        Location::Postgres(good),
        &["create-user", "--username", "yvonne", "--role", "admin"],
        "trace",
    )
    .await;
    assert!(stdout.contains("one-time password: "), "{stdout}");
    assert!(!stderr.contains(cluster.password()), "{stderr}");
}
