//! Shared helpers for the end-to-end tests: the server in-process on 127.0.0.1:0 with its own
//! database file and ready-made staff, patients, goals and robots ([`spawn_app`]), the error shape
//! every API error has ([`assert_error`]), the real `server` binary as a child process for
//! restart and crash tests ([`process`]), the real `robot-agent` against it ([`agent`]), and
//! the pages through a cookie session ([`web`]), a simulated patient's session logs
//! ([`simulate`]), and the database each test runs on, SQLite or PostgreSQL ([`testdb`]).
pub mod agent;
pub mod process;
pub mod simulate;
pub mod testdb;
pub mod web;

use std::path::PathBuf;
use std::time::Duration;

use reqwest::{Client, Response};
use serde_json::{Value, json};
use server::config::Config;
use server::db;
use server::db::Location;
use server::domain::{GoalSettings, GoalStatus, Role};
use server::service::{robots, users};
use server::startup::Application;
use sqlx::AnyPool;
use tempfile::TempDir;

pub use process::{
    ServerCommand, ServerProcess, run_admin, server_binary, start_worker, start_worker_of,
};

/// A staff account with its password and a personal API token.
#[derive(Debug, Clone)]
pub struct StaffCreds {
    pub user_id: String,
    pub username: String,
    pub password: String,
    pub token: String,
}

/// A robot and its token.
#[derive(Debug, Clone)]
pub struct RobotCreds {
    pub robot_id: String,
    pub patient_id: String,
    pub token: String,
}

/// A patient with one active goal (advice set `pelvic_tilt`, targets `back`) and one robot.
#[derive(Debug, Clone)]
pub struct PatientFixture {
    pub patient_id: String,
    pub goal_id: String,
    pub robot: RobotCreds,
}

/// A running in-process server and its fixtures.
///
/// Patient `a` is linked to `therapist` and `caregiver`; patient `b` to `other_therapist` and
/// `other_caregiver`. `admin` is linked to nobody.
pub struct TestApp {
    pub base: String,
    /// The app's database (a file in its temp dir, or a PostgreSQL database: [`testdb`]).
    pub db: Location,
    /// The app's own pool, for raw SQL on either backend (`$1` placeholders).
    pub pool: AnyPool,
    pub client: Client,
    pub admin: StaffCreds,
    pub therapist: StaffCreds,
    pub caregiver: StaffCreds,
    pub other_therapist: StaffCreds,
    pub other_caregiver: StaffCreds,
    pub a: PatientFixture,
    pub b: PatientFixture,
    _dir: TempDir,
}

/// Starts the server in-process on a free port over a fresh database ([`testdb::fresh_db`]), with
/// fixtures.
pub async fn spawn_app() -> TestApp {
    spawn_app_with(|_| {}).await
}

/// Like [`spawn_app`], letting the test adjust the configuration first (a `db` it sets is
/// the app's [`TestApp::db`]).
pub async fn spawn_app_with(adjust: impl FnOnce(&mut Config)) -> TestApp {
    let dir = tempfile::tempdir().expect("temp dir");
    let db = testdb::fresh_db(dir.path()).await;
    spawn_in(dir, db, adjust).await
}

/// Like [`spawn_app`] on a SQLite file whatever `ROBOTA_TEST_DB` says: for tests of SQLite's
/// own files (modes, `VACUUM INTO` backups).
pub async fn spawn_sqlite_app() -> TestApp {
    let dir = tempfile::tempdir().expect("temp dir");
    let db = Location::Sqlite(dir.path().join("robota.db"));
    spawn_in(dir, db, |_| {}).await
}

async fn spawn_in(dir: TempDir, db: Location, adjust: impl FnOnce(&mut Config)) -> TestApp {
    let mut config = Config::for_db(&db);
    adjust(&mut config);
    let db = config.db.clone();
    let app = Application::build(config).await.expect("build app");
    let port = app.port();
    let pool = app.state().db.clone();
    tokio::spawn(app.run_until(std::future::pending()));
    let fixtures = seed(&pool).await;
    TestApp {
        base: format!("http://127.0.0.1:{port}"),
        db,
        pool,
        client: client(),
        admin: fixtures.0,
        therapist: fixtures.1,
        caregiver: fixtures.2,
        other_therapist: fixtures.3,
        other_caregiver: fixtures.4,
        a: fixtures.5,
        b: fixtures.6,
        _dir: dir,
    }
}

/// An HTTP client that keeps no cookies (API calls carry bearer tokens).
pub fn client() -> Client {
    Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .timeout(Duration::from_secs(30))
        .build()
        .expect("client")
}

type Fixtures = (
    StaffCreds,
    StaffCreds,
    StaffCreds,
    StaffCreds,
    StaffCreds,
    PatientFixture,
    PatientFixture,
);

/// Creates the fixtures through the server's own library functions.
async fn seed(pool: &AnyPool) -> Fixtures {
    let mut conn = pool.acquire().await.expect("conn");
    let mut staff = Vec::new();
    for (name, role) in [
        ("admin", Role::Admin),
        ("therapist", Role::Therapist),
        ("caregiver", Role::Caregiver),
        ("other-therapist", Role::Therapist),
        ("other-caregiver", Role::Caregiver),
    ] {
        let (user, password) = users::insert(&mut conn, name, None, role)
            .await
            .expect("create user");
        let token = users::issue_token(&mut conn, user.id, "test")
            .await
            .expect("create token")
            .token;
        staff.push(StaffCreds {
            user_id: user.id.to_string(),
            username: user.username,
            password,
            token,
        });
    }
    let mut patients = Vec::new();
    for (name, linked) in [
        ("Patient A", [&staff[1], &staff[2]]),
        ("Patient B", [&staff[3], &staff[4]]),
    ] {
        let p = db::patients::insert(
            &mut conn,
            &db::patients::PatientFields {
                display_name: name.into(),
                date_of_birth: Some("1960-01-01".into()),
                notes: String::new(),
                timezone: "UTC".into(),
            },
        )
        .await
        .expect("patient");
        for s in linked {
            db::patients::link(&mut conn, p.id, s.user_id.parse().expect("user id"))
                .await
                .expect("link");
        }
        let goal_id = db::goals::insert(
            &mut conn,
            p.id,
            "pelvic_tilt",
            &GoalSettings {
                advice_text: "Stretch your back".into(),
                sessions_per_day: 2,
                session_length_s: 600.0,
                break_time_s: 300.0,
                start_date: time::macros::date!(2026 - 01 - 01),
                end_date: None,
                priority: 0,
                steering: Default::default(),
            },
            GoalStatus::Active,
            linked[0].user_id.parse().expect("user id"),
        )
        .await
        .expect("goal");
        let registered = robots::insert(&mut conn, p.id, "robot")
            .await
            .expect("robot");
        patients.push(PatientFixture {
            patient_id: p.id.to_string(),
            goal_id: goal_id.to_string(),
            robot: RobotCreds {
                robot_id: registered.robot.id.to_string(),
                patient_id: p.id.to_string(),
                token: registered.token,
            },
        });
    }
    let b = patients.pop().unwrap();
    let a = patients.pop().unwrap();
    let mut s = staff.into_iter();
    (
        s.next().unwrap(),
        s.next().unwrap(),
        s.next().unwrap(),
        s.next().unwrap(),
        s.next().unwrap(),
        a,
        b,
    )
}

impl TestApp {
    pub fn url(&self, path: &str) -> String {
        format!("{}{}", self.base, path)
    }

    pub async fn get(&self, path: &str, token: &str) -> Response {
        self.client
            .get(self.url(path))
            .bearer_auth(token)
            .send()
            .await
            .expect("request")
    }

    /// A GET without credentials (health, metrics, static files, pages signed out).
    pub async fn get_anonymous(&self, path: &str) -> Response {
        self.client
            .get(self.url(path))
            .send()
            .await
            .expect("request")
    }

    pub async fn post(&self, path: &str, token: &str, body: &Value) -> Response {
        self.client
            .post(self.url(path))
            .bearer_auth(token)
            .json(body)
            .send()
            .await
            .expect("request")
    }

    pub async fn patch(&self, path: &str, token: &str, body: &Value) -> Response {
        self.client
            .patch(self.url(path))
            .bearer_auth(token)
            .json(body)
            .send()
            .await
            .expect("request")
    }

    pub async fn delete(&self, path: &str, token: &str) -> Response {
        self.client
            .delete(self.url(path))
            .bearer_auth(token)
            .send()
            .await
            .expect("request")
    }

    /// Uploads a session log with a robot token.
    pub async fn upload(&self, token: &str, log: &Value) -> Response {
        self.post("/api/v1/robot/sessions", token, log).await
    }

    /// Uploads a raw session-log body with a robot token.
    pub async fn upload_raw(&self, token: &str, body: impl Into<reqwest::Body>) -> Response {
        self.client
            .post(self.url("/api/v1/robot/sessions"))
            .bearer_auth(token)
            .header("content-type", "application/json")
            .body(body)
            .send()
            .await
            .expect("request")
    }

    /// Rows in a table.
    pub async fn count(&self, table: &str) -> i64 {
        count_rows(&self.pool, table).await
    }
}

/// A database file in `dir` migrated as a server before migration `before` (e.g. `"0014"`)
/// left it, for upgrade tests: fill it with old rows, close it, then open it with
/// `server::db::connect`, which runs the rest.
pub async fn database_before(dir: &std::path::Path, before: &str) -> (PathBuf, AnyPool) {
    let old = dir.join("migrations");
    std::fs::create_dir(&old).expect("migrations dir");
    let all = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../migrations");
    for f in std::fs::read_dir(&all).expect("migrations") {
        let f = f.expect("migration");
        if f.file_name().to_string_lossy().as_ref() < before {
            std::fs::copy(f.path(), old.join(f.file_name())).expect("copy migration");
        }
    }
    let db = dir.join("robota.db");
    let options = sqlx::sqlite::SqliteConnectOptions::new()
        .filename(&db)
        .create_if_missing(true);
    sqlx::any::install_default_drivers();
    let url = sqlx::ConnectOptions::to_url_lossy(&options);
    let pool = AnyPool::connect(url.as_str()).await.expect("old database");
    sqlx::migrate::Migrator::new(old.as_path())
        .await
        .expect("old migrations")
        .run(&pool)
        .await
        .expect("migrate");
    (db, pool)
}

/// The database of [`database_before`] after its old rows are in: closed, then opened as the
/// server opens it (running the remaining migrations).
pub async fn upgraded(db: &std::path::Path, old: AnyPool) -> AnyPool {
    old.close().await;
    server::db::connect(db).await.expect("upgrade")
}

/// The tables of the app's schema (sqlx's `_sqlx_migrations` too), by name, on either backend.
pub async fn table_names(pool: &AnyPool) -> Vec<String> {
    let sql = match db::backend(pool) {
        db::Backend::Sqlite => {
            "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE 'sqlite_%' \
             ORDER BY name"
        }
        db::Backend::Postgres => {
            "SELECT table_name::text FROM information_schema.tables WHERE table_schema = 'public' \
             AND table_type = 'BASE TABLE' ORDER BY table_name"
        }
    };
    sqlx::query_scalar(sql)
        .fetch_all(pool)
        .await
        .expect("tables")
}

/// Rows in a table of any database.
pub async fn count_rows(pool: &AnyPool, table: &str) -> i64 {
    assert!(table.chars().all(|c| c.is_ascii_lowercase() || c == '_'));
    sqlx::query_scalar(sqlx::AssertSqlSafe(format!("SELECT COUNT(*) FROM {table}")))
        .fetch_one(pool)
        .await
        .expect("count")
}

/// A valid session log for a goal: 10 minutes, two activities, a break prompt.
pub fn session_log(goal_id: &str) -> Value {
    json!({
        "session_id": uuid::Uuid::new_v4(),
        "goal_id": goal_id,
        "goal_version": 1,
        "plan_version": 0,
        "started_at": "2026-03-01T10:00:00Z",
        "ended_at": "2026-03-01T10:10:00Z",
        "end_reason": "time_budget",
        "activities": [
            { "option": "back.standing", "started_at": "2026-03-01T10:00:30Z", "duration_s": 95.0 },
            { "option": "neck.non_standing", "started_at": "2026-03-01T10:02:30Z", "duration_s": 150.0 },
            { "option": "back.non_standing", "started_at": "2026-03-01T10:05:30Z", "duration_s": 200.0 }
        ],
        "events": [ { "kind": "break_prompt", "at": "2026-03-01T10:05:05Z" } ]
    })
}

/// Asserts that `response` is an API error with `status` whose JSON body is `{error, message,
/// field}` naming `field` (`None`: none); returns the body for further checks.
pub async fn assert_error<'a>(
    response: Response,
    status: u16,
    field: impl Into<Option<&'a str>>,
) -> protocol::ErrorBody {
    let got = response.status().as_u16();
    let text = response.text().await.expect("error body");
    assert_eq!(got, status, "{text}");
    let body: protocol::ErrorBody =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("not an error body ({e}): {text}"));
    assert_eq!(body.field.as_deref(), field.into(), "{text}");
    body
}
