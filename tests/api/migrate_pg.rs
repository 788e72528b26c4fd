//! `server migrate-to-postgres`: a clinic written on SQLite (the demo, with finished inference
//! jobs and robots that fetched their plans) moves into PostgreSQL with every row, and two
//! servers, one on each, answer the same reads; the refusals (a used target, a file that is not
//! a RobOTA database at this binary's migrations, text PostgreSQL cannot hold) name what is
//! wrong and leave the target as it was. Runs on both `ROBOTA_TEST_DB` settings alike: the
//! source is always a SQLite file and the target a database of the tests' PostgreSQL cluster.
use std::path::Path;
use std::process::Output;
use std::time::{Duration, Instant};

use robota_e2e::testdb::{cluster, fresh_postgres_db};
use robota_e2e::{ServerProcess, client, count_rows, server_binary, spawn_sqlite_app, table_names};
use serde_json::{Value, json};
use server::db::Location;
use sqlx::AnyPool;

/// Runs the real binary: `server migrate-to-postgres --from <from> --to <to>`.
async fn migrate(from: &Path, to: &Location) -> Output {
    let out = tokio::process::Command::new(server_binary())
        .arg("migrate-to-postgres")
        .arg("--from")
        .arg(from)
        .arg("--to")
        .arg(to.to_arg())
        .env("ROBOTA_LOG", "info")
        .output()
        .await
        .expect("run the server binary");
    let (stdout, stderr) = texts(&out);
    let password = cluster().password();
    assert!(
        !stdout.contains(password) && !stderr.contains(password),
        "the password was printed:\n{stdout}\n{stderr}"
    );
    out
}

fn texts(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs the migration, asserting it succeeds; returns its stdout.
async fn migrate_ok(from: &Path, to: &Location) -> String {
    let out = migrate(from, to).await;
    let (stdout, stderr) = texts(&out);
    assert!(
        out.status.success(),
        "migration failed:\n{stdout}\n{stderr}"
    );
    stdout
}

/// Runs the migration, asserting it fails; returns its stderr.
async fn migrate_refused(from: &Path, to: &Location) -> String {
    let out = migrate(from, to).await;
    let (stdout, stderr) = texts(&out);
    assert!(!out.status.success(), "migration succeeded:\n{stdout}");
    stderr
}

/// Every table's rows, `_sqlx_migrations` too (each side has its own, of the same versions).
async fn counts(pool: &AnyPool) -> Vec<(String, i64)> {
    let mut all = Vec::new();
    for table in table_names(pool).await {
        let n = count_rows(pool, &table).await;
        all.push((table, n));
    }
    all
}

async fn get_json(http: &reqwest::Client, url: &str, token: &str) -> Value {
    let r = http.get(url).bearer_auth(token).send().await.unwrap();
    assert_eq!(r.status(), 200, "{url}");
    r.json().await.unwrap()
}

/// Waits (at most 120 s) until no patient of `creds` has a queued or running job.
async fn wait_for_jobs(base: &str, token: &str, creds: &Value) {
    let http = client();
    let deadline = Instant::now() + Duration::from_secs(120);
    for p in creds["patients"].as_array().unwrap() {
        let url = format!(
            "{base}/api/v1/patients/{}/jobs",
            p["patient_id"].as_str().unwrap()
        );
        loop {
            let jobs = get_json(&http, &url, token).await;
            let jobs = jobs.as_array().unwrap();
            if !jobs.is_empty() && jobs.iter().all(|j| j["state"] == "succeeded") {
                break;
            }
            assert!(Instant::now() < deadline, "demo jobs not done: {jobs:?}");
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    }
}

/// The same GET on both servers: the same status and ETag, and the same JSON (or text). Sums
/// of doubles may differ in their last bits between the backends (SQLite's `SUM` compensates
/// rounding, PostgreSQL's adds in its own order), so numbers agree to a relative 1e-12.
async fn same_answer(lite: &ServerProcess, pg: &ServerProcess, path: &str, token: &str) -> Value {
    let http = client();
    let mut answers = Vec::new();
    for server in [lite, pg] {
        let r = http
            .get(server.url(path))
            .bearer_auth(token)
            .send()
            .await
            .unwrap();
        let status = r.status();
        let etag = r.headers().get("etag").cloned();
        answers.push((status, etag, r.text().await.unwrap()));
    }
    let (lite, pg) = (&answers[0], &answers[1]);
    assert_eq!(lite.0, 200, "{path}: {}", lite.2);
    assert_eq!(
        (lite.0, &lite.1),
        (pg.0, &pg.1),
        "{path}: status or ETag differ"
    );
    let (Ok(a), Ok(b)) = (
        serde_json::from_str::<Value>(&lite.2),
        serde_json::from_str::<Value>(&pg.2),
    ) else {
        assert_eq!(lite.2, pg.2, "{path}");
        return Value::Null;
    };
    if let Some(at) = first_difference(&a, &b, String::new()) {
        panic!("{path} answers differently on SQLite and on PostgreSQL at {at}");
    }
    a
}

/// Where two JSON documents differ (a JSON pointer and both values), if they do.
fn first_difference(a: &Value, b: &Value, at: String) -> Option<String> {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) if x != y => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            ((x - y).abs() > 1e-12 * x.abs().max(y.abs())).then(|| format!("{at}: {x} vs {y}"))
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (x, y))| first_difference(x, y, format!("{at}/{i}"))),
        (Value::Object(x), Value::Object(y)) if x.keys().eq(y.keys()) => x
            .iter()
            .find_map(|(k, v)| first_difference(v, &y[k], format!("{at}/{k}"))),
        _ => (a != b).then(|| format!("{at}: {a} vs {b}")),
    }
}

/// Every row of every table, each value as read (booleans as 0/1, doubles by their bits),
/// sorted: what a copy must carry over unchanged.
async fn contents(pool: &AnyPool, tables: &server::to_postgres::schema::Schema) -> Vec<String> {
    use server::to_postgres::schema::Kind;
    use sqlx::Row;
    let mut all = Vec::new();
    for (table, columns) in tables {
        let list: Vec<String> = columns
            .iter()
            .map(|c| match c.kind {
                Kind::Boolean => format!("CAST(\"{0}\" AS INTEGER) AS \"{0}\"", c.name),
                _ => format!("\"{}\"", c.name),
            })
            .collect();
        let sql = format!("SELECT {} FROM \"{table}\"", list.join(", "));
        for row in sqlx::query(sqlx::AssertSqlSafe(sql))
            .fetch_all(pool)
            .await
            .unwrap()
        {
            let values: Vec<String> = columns
                .iter()
                .enumerate()
                .map(|(i, c)| match c.kind {
                    Kind::Integer | Kind::Boolean => format!("{:?}", row.get::<Option<i64>, _>(i)),
                    Kind::Double => format!("{:?}", row.get::<Option<f64>, _>(i).map(f64::to_bits)),
                    Kind::Text => format!("{:?}", row.get::<Option<String>, _>(i)),
                    Kind::Bytes => format!("{:?}", row.get::<Option<Vec<u8>>, _>(i)),
                })
                .collect();
            all.push(format!("{table}: {}", values.join(", ")));
        }
    }
    all.sort();
    all
}

#[tokio::test]
async fn a_demo_clinic_moves_to_postgres_with_every_row_and_reads_the_same() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("clinic").join("robota.db");
    // The clinic: the demo's patients, eight days of sessions and each patient's finished
    // inference job; then every robot fetches its plan (plan versions, fetched versions), a
    // goal is made through a one-time form key, and a therapist signs in on the pages.
    let server = ServerProcess::start(&file, &["--demo"]).await;
    let creds: Value = serde_json::from_slice(
        &std::fs::read(file.parent().unwrap().join("demo-credentials.json")).unwrap(),
    )
    .unwrap();
    let admin = creds["staff"][0].clone();
    let therapist = creds["staff"][1].clone();
    assert_eq!(
        (admin["role"].as_str(), therapist["role"].as_str()),
        (Some("admin"), Some("therapist"))
    );
    let staff_token = therapist["api_token"].as_str().unwrap().to_owned();
    wait_for_jobs(&server.base, &staff_token, &creds).await;
    let http = client();
    for robot in creds["robots"].as_array().unwrap() {
        let r = http
            .get(server.url("/api/v1/robot/plan"))
            .bearer_auth(robot["token"].as_str().unwrap())
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
    }
    let patient = creds["patients"][0]["patient_id"]
        .as_str()
        .unwrap()
        .to_owned();
    let r = http
        .post(server.url(&format!("/api/v1/patients/{patient}/goals")))
        .bearer_auth(&staff_token)
        .json(&json!({ "advice_set": "wrist_tension", "submission_key": uuid::Uuid::new_v4() }))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let pages = robota_e2e::web::signed_in(
        &server.base,
        therapist["username"].as_str().unwrap(),
        therapist["password"].as_str().unwrap(),
    )
    .await;
    server.stop().await;

    let pg = fresh_postgres_db().await;
    let started = Instant::now();
    let stdout = migrate_ok(&file, &pg).await;
    let took = started.elapsed();

    // Every table has the rows it had, and the command's table of counts says so.
    let lite_pool = server::db::connect(&file).await.unwrap();
    let pg_pool = server::db::connect(&pg).await.unwrap();
    let lite_counts = counts(&lite_pool).await;
    assert_eq!(lite_counts, counts(&pg_pool).await);
    // And every value, read back through each backend.
    let tables = {
        use sqlx::ConnectOptions;
        let mut conn = sqlx::sqlite::SqliteConnectOptions::new()
            .filename(&file)
            .read_only(true)
            .connect()
            .await
            .unwrap();
        server::to_postgres::schema::sqlite(&mut conn)
            .await
            .unwrap()
    };
    let lite_rows = contents(&lite_pool, &tables).await;
    assert_eq!(
        lite_rows.len() as i64,
        lite_counts
            .iter()
            .filter(|(t, _)| t != "_sqlx_migrations")
            .map(|(_, n)| n)
            .sum::<i64>()
    );
    let pg_rows = contents(&pg_pool, &tables).await;
    if let Some((a, b)) = lite_rows.iter().zip(&pg_rows).find(|(a, b)| a != b) {
        panic!("a row changed in the copy:\n  SQLite:     {a}\n  PostgreSQL: {b}");
    }
    let rows: i64 = lite_counts
        .iter()
        .filter(|(t, _)| t != "_sqlx_migrations")
        .map(|(_, n)| n)
        .sum();
    for (table, n) in lite_counts.iter().filter(|(t, _)| t != "_sqlx_migrations") {
        let line = stdout
            .lines()
            .find(|l| l.split_whitespace().next() == Some(table.as_str()))
            .unwrap_or_else(|| panic!("no count of {table} in:\n{stdout}"));
        let numbers: Vec<&str> = line.split_whitespace().skip(1).collect();
        assert_eq!(numbers, [n.to_string(), n.to_string()], "{line}");
    }
    for filled in [
        "users",
        "api_tokens",
        "web_sessions",
        "patients",
        "patient_staff",
        "goals",
        "goal_versions",
        "robots",
        "session_logs",
        "session_activities",
        "session_events",
        "audit_log",
        "inference_jobs",
        "model_versions",
        "current_models",
        "plan_versions",
        "submission_keys",
    ] {
        let n = lite_counts.iter().find(|(t, _)| t == filled).unwrap().1;
        assert!(
            n > 0,
            "the demo clinic has no {filled}: the test copies nothing there"
        );
    }
    eprintln!(
        "migrated the demo clinic ({rows} rows) in {took:.2?} ({:.0} rows/s, process included)\n{stdout}",
        rows as f64 / took.as_secs_f64()
    );

    // One server on each database, with no workers (nothing changes under the comparison).
    let lite = ServerProcess::start(&file, &["--workers", "0"]).await;
    let on_pg = ServerProcess::start(&pg, &["--workers", "0"]).await;
    let admin_token = admin["api_token"].as_str().unwrap();
    same_answer(&lite, &on_pg, "/api/v1/audit?limit=1000", admin_token).await;
    same_answer(&lite, &on_pg, "/api/v1/users", admin_token).await;
    same_answer(&lite, &on_pg, "/api/v1/robots", admin_token).await;
    same_answer(
        &lite,
        &on_pg,
        "/api/v1/catalogues/prehab-rsi/options",
        &staff_token,
    )
    .await;
    let patients = same_answer(&lite, &on_pg, "/api/v1/patients", &staff_token).await;
    assert_eq!(patients.as_array().unwrap().len(), 4);
    for p in patients.as_array().unwrap() {
        let id = p["id"].as_str().or(p["patient_id"].as_str()).unwrap();
        let base = format!("/api/v1/patients/{id}");
        same_answer(&lite, &on_pg, &base, &staff_token).await;
        let goals = same_answer(&lite, &on_pg, &format!("{base}/goals"), &staff_token).await;
        let goal = goals[0]["id"]
            .as_str()
            .or(goals[0]["goal_id"].as_str())
            .unwrap();
        same_answer(
            &lite,
            &on_pg,
            &format!("{base}/goals/{goal}/versions"),
            &staff_token,
        )
        .await;
        let sessions = same_answer(
            &lite,
            &on_pg,
            &format!("{base}/sessions?limit=1000"),
            &staff_token,
        )
        .await;
        assert_eq!(sessions.as_array().unwrap().len(), 16, "{sessions}");
        let session = sessions[3]["session_id"].as_str().unwrap();
        same_answer(
            &lite,
            &on_pg,
            &format!("{base}/sessions/{session}"),
            &staff_token,
        )
        .await;
        for read in [
            "models/current",
            "models",
            "jobs",
            "plan",
            "robots",
            "staff",
            "reports/preferences",
            "reports/motivation",
            "reports/capability",
            "reports/quality",
        ] {
            same_answer(&lite, &on_pg, &format!("{base}/{read}"), &staff_token).await;
        }
    }
    // The robots, as their tokens see it: the plan each fetched (the same version and ETag).
    for robot in creds["robots"].as_array().unwrap() {
        let token = robot["token"].as_str().unwrap();
        same_answer(&lite, &on_pg, "/api/v1/robot/me", token).await;
        same_answer(&lite, &on_pg, "/api/v1/robot/plan", token).await;
    }

    // Staff sign in with their passwords, a page session and personal tokens still hold; a
    // wrong password still fails.
    let login = |password: &str| json!({ "username": admin["username"], "password": password, "token_name": "after the move" });
    let r = http
        .post(on_pg.url("/api/v1/auth/login"))
        .json(&login(admin["password"].as_str().unwrap()))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201, "{}", r.text().await.unwrap());
    let r = http
        .post(on_pg.url("/api/v1/auth/login"))
        .json(&login("not the password at all"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 401);
    let r = pages.get(on_pg.url("/patients")).send().await.unwrap();
    assert_eq!(r.status(), 200, "the page session did not survive the move");

    // The next catalogue option and audit entry continue the copied insertion order.
    let r = http
        .post(on_pg.url("/api/v1/catalogues/prehab-rsi/options"))
        .bearer_auth(admin_token)
        .json(&json!({
            "id": "back.standing.wall", "group": "back", "variant": "standing",
            "title": "Wall slide", "instructions": "Slide slowly down a wall and back up."
        }))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201, "{}", r.text().await.unwrap());
    for (table, newest) in [
        ("catalogue_options", "id = 'back.standing.wall'"),
        (
            "audit_log",
            "entity = 'catalogue_option' AND action = 'create'",
        ),
    ] {
        let (new, old): (i64, i64) = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT (SELECT MAX(rowid) FROM {table} WHERE {newest}), \
             (SELECT MAX(rowid) FROM {table} WHERE NOT ({newest}))"
        )))
        .fetch_one(&pg_pool)
        .await
        .unwrap();
        assert!(
            new > old,
            "{table}: the new row's rowid {new} is not after {old}"
        );
    }
}

#[tokio::test]
async fn a_target_that_holds_clinic_data_is_refused_naming_the_table() {
    let app = spawn_sqlite_app().await;
    let Location::Sqlite(file) = &app.db else {
        unreachable!()
    };

    // A database a server already runs a clinic on (one user made by the admin command).
    let used = fresh_postgres_db().await;
    robota_e2e::run_admin(
        &used,
        &["create-user", "--username", "alice", "--role", "therapist"],
        "warn",
    )
    .await;
    let err = migrate_refused(file, &used).await;
    assert!(err.contains("already holds clinic data"), "{err}");
    assert!(err.contains("`users`"), "{err}");
    assert!(!err.contains("`patients`"), "an empty table named: {err}");
    let pool = server::db::connect(&used).await.unwrap();
    assert_eq!(
        (
            count_rows(&pool, "users").await,
            count_rows(&pool, "patients").await
        ),
        (1, 0)
    );

    // A second copy into a database the first one filled: no half-merge either.
    let target = fresh_postgres_db().await;
    migrate_ok(file, &target).await;
    let err = migrate_refused(file, &target).await;
    assert!(err.contains("already holds clinic data"), "{err}");
    for table in ["users", "patients", "robots"] {
        assert!(
            err.contains(&format!("`{table}`")),
            "{table} not named: {err}"
        );
    }
    let pool = server::db::connect(&target).await.unwrap();
    assert_eq!(count_rows(&pool, "users").await, app.count("users").await);
}

#[tokio::test]
async fn a_file_that_is_not_a_robota_database_at_these_migrations_is_refused_before_the_target_is_touched()
 {
    sqlx::any::install_default_drivers();
    let dir = tempfile::tempdir().unwrap();
    let target = fresh_postgres_db().await;

    let missing = dir.path().join("missing.db");
    let text = dir.path().join("notes.txt");
    std::fs::write(&text, "a shopping list, not a database\n".repeat(200)).unwrap();
    let other = dir.path().join("other.db");
    {
        let pool = AnyPool::connect(&format!("sqlite://{}?mode=rwc", other.display()))
            .await
            .unwrap();
        sqlx::query("CREATE TABLE recipes (name TEXT)")
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
    }
    let behind_dir = dir.path().join("behind");
    std::fs::create_dir(&behind_dir).unwrap();
    let (behind, old) = robota_e2e::database_before(&behind_dir, "0018").await;
    old.close().await;
    let ahead = dir.path().join("ahead.db");
    {
        let pool = server::db::connect(&ahead).await.unwrap();
        sqlx::query(
            "INSERT INTO _sqlx_migrations (version, description, success, checksum, \
             execution_time) VALUES (9999, 'from a newer server', TRUE, x'00', 0)",
        )
        .execute(&pool)
        .await
        .unwrap();
        pool.close().await;
    }

    for (file, says) in [
        (&missing, &["no such file"][..]),
        (&text, &["is not a SQLite database"]),
        (&other, &["is not a RobOTA database", "`_sqlx_migrations`"]),
        (&behind, &["behind", "18 (job lease)"]),
        (&ahead, &["ahead", "9999 (from a newer server)"]),
    ] {
        let err = migrate_refused(file, &target).await;
        for words in says {
            assert!(
                err.contains(words),
                "{}: {words:?} not in {err}",
                file.display()
            );
        }
        assert!(
            err.contains(&file.display().to_string()),
            "the file is not named: {err}"
        );
    }
    // A URL that does not parse is refused without quoting it (its password neither).
    let bad = Location::Postgres(format!(
        "postgres://robota:{}@127.0.0.1:notaport/x",
        cluster().password()
    ));
    let err = migrate_refused(&ahead, &bad).await;
    assert!(err.contains("invalid PostgreSQL URL"), "{err}");
    let err = migrate_refused(&ahead, &Location::Sqlite("other.db".into())).await;
    assert!(err.contains("expected a postgres:// URL"), "{err}");

    // Not even migrated: the target has no table at all.
    let Location::Postgres(url) = &target else {
        unreachable!()
    };
    let pool = AnyPool::connect(url).await.unwrap();
    assert_eq!(table_names(&pool).await, Vec::<String>::new());
}

#[tokio::test]
async fn text_postgres_cannot_hold_fails_the_copy_naming_its_row_and_leaves_the_target_empty() {
    let app = spawn_sqlite_app().await;
    let Location::Sqlite(file) = &app.db else {
        unreachable!()
    };
    // The API refuses NULs in text; a file edited by hand (or by an older server) may hold one.
    sqlx::query("UPDATE patients SET notes = 'before' || char(0) || 'after' WHERE id = $1")
        .bind(&app.a.patient_id)
        .execute(&app.pool)
        .await
        .unwrap();
    let target = fresh_postgres_db().await;
    let err = migrate_refused(file, &target).await;
    for words in [
        "table patients",
        &format!("id = '{}'", app.a.patient_id),
        "column notes",
        "NUL",
        "nothing was copied",
    ] {
        assert!(err.contains(words), "{words:?} not in {err}");
    }
    let pool = server::db::connect(&target).await.unwrap();
    for table in ["users", "patients", "goals"] {
        assert_eq!(
            count_rows(&pool, table).await,
            0,
            "{table} kept rows of a failed copy"
        );
    }

    // Mended, the same target takes the clinic: the failed copy left it as fresh as it was.
    sqlx::query("UPDATE patients SET notes = 'mended' WHERE id = $1")
        .bind(&app.a.patient_id)
        .execute(&app.pool)
        .await
        .unwrap();
    migrate_ok(file, &target).await;
    assert_eq!(count_rows(&pool, "patients").await, 2);
    let notes: String = sqlx::query_scalar("SELECT notes FROM patients WHERE id = $1")
        .bind(&app.a.patient_id)
        .fetch_one(&pool)
        .await
        .unwrap();
    assert_eq!(notes, "mended");
}
