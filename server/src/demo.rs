//! Demo data for `--demo`: staff of every role, four patients with goals and robots, and a
//! `demo-credentials.json` so scripts can drive the API. Later features extend [`seed`]
//! (simulated sessions, models) by adding steps after the ones here.
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};
use sqlx::AnyPool;

use crate::db;
use crate::domain::{Action, Entity, Timestamp, UserId};
use crate::domain::{GoalSettings, GoalStatus, Role};
use crate::service::audit::{self, Actor};
use crate::service::{robots as robot_service, users};

/// Everything `demo-credentials.json` holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DemoCredentials {
    pub base_url: String,
    /// One login and one personal API token per role.
    pub staff: Vec<DemoStaff>,
    pub patients: Vec<DemoPatient>,
    pub robots: Vec<DemoRobot>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DemoStaff {
    pub role: String,
    pub username: String,
    pub password: String,
    pub api_token: String,
    pub user_id: String,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DemoPatient {
    pub patient_id: String,
    pub display_name: String,
    pub goal_ids: Vec<String>,
    /// Whether the demo caregiver is linked to this patient (the therapist is linked to all).
    pub caregiver_linked: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DemoRobot {
    pub robot_id: String,
    pub name: String,
    pub patient_id: String,
    pub token: String,
}

/// `demo-credentials.json` beside the database file.
pub fn credentials_path(db: &crate::db::Location) -> PathBuf {
    let dir = match db {
        crate::db::Location::Sqlite(path) => path.parent().unwrap_or_else(|| Path::new(".")),
        // A PostgreSQL database has no directory of ours: the default one's, `./data`.
        crate::db::Location::Postgres(_) => Path::new("data"),
    };
    dir.join("demo-credentials.json")
}

/// Writes the credentials file, readable by the owner only.
pub fn write_credentials(path: &Path, creds: &DemoCredentials) -> anyhow::Result<()> {
    let json = serde_json::to_vec_pretty(creds)?;
    // Beside a PostgreSQL database there is no directory of ours yet: `./data`, owner-only.
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        crate::db::private_dir(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    // Created owner-only before the secrets go in.
    crate::db::private_file(path).with_context(|| format!("creating {}", path.display()))?;
    std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))?;
    }
    Ok(())
}

const PATIENTS: [(&str, &str, &[&str]); 4] = [
    (
        "Anna de Vries",
        "1958-04-12",
        &["pelvic_tilt", "wrist_tension"],
    ),
    ("Bram Janssen", "1949-11-03", &["kyphotic_posture"]),
    (
        "Carla Bakker",
        "1962-07-21",
        &["hip_knee_flexion", "forward_head_posture"],
    ),
    (
        "Dirk Visser",
        "1955-02-28",
        &["limited_hallux_dorsiflexion"],
    ),
];

/// The settings of a demo patient's `j`-th goal (the first has the highest priority) with the
/// advice set's text: twice a day, 600 s with a break prompt at 300 s, started when the
/// simulated history (`demo_history`) starts.
pub fn goal_settings(advice_text: String, j: usize) -> GoalSettings {
    GoalSettings {
        advice_text,
        sessions_per_day: 2,
        session_length_s: 600.0,
        break_time_s: 300.0,
        start_date: time::OffsetDateTime::now_utc().date()
            - time::Duration::days(crate::demo_history::DAYS),
        end_date: None,
        priority: 10 - j as i64,
        steering: Default::default(),
    }
}

/// Seeds demo data into a database without users; `None` when it already has some.
pub async fn seed(pool: &AnyPool, base_url: &str) -> anyhow::Result<Option<DemoCredentials>> {
    let mut tx = db::begin_write(pool).await?;
    if db::users::count(&mut tx).await? > 0 {
        return Ok(None);
    }
    let err = |e: crate::ApiError| anyhow::anyhow!("{}", e.body().message);
    let mut staff = Vec::new();
    for (role, username, display) in [
        (Role::Admin, "admin", "Ada Admin"),
        (Role::Therapist, "therapist", "Theo Therapist"),
        (Role::Caregiver, "caregiver", "Cora Caregiver"),
    ] {
        let (user, password) = users::insert(&mut tx, username, Some(display), role)
            .await
            .map_err(err)?;
        let api_token = users::issue_token(&mut tx, user.id, "demo")
            .await
            .map_err(err)?
            .token;
        staff.push(DemoStaff {
            role: role.as_str().into(),
            username: user.username,
            password,
            api_token,
            user_id: user.id.to_string(),
        });
    }
    let therapist_id: UserId = staff[1].user_id.parse()?;
    let caregiver_id: UserId = staff[2].user_id.parse()?;

    let mut patients = Vec::new();
    let mut robots = Vec::new();
    for (i, (name, dob, sets)) in PATIENTS.iter().enumerate() {
        let patient = db::patients::insert(
            &mut tx,
            &db::patients::PatientFields {
                display_name: (*name).into(),
                date_of_birth: Some((*dob).into()),
                notes: "Demo patient.".into(),
                timezone: "Europe/Amsterdam".into(),
            },
        )
        .await?;
        db::patients::link(&mut tx, patient.id, therapist_id).await?;
        let caregiver_linked = i < 2;
        if caregiver_linked {
            db::patients::link(&mut tx, patient.id, caregiver_id).await?;
        }
        let mut goal_ids = Vec::new();
        for (j, key) in sets.iter().enumerate() {
            let set = db::advice_sets::get(&mut tx, key)
                .await?
                .with_context(|| format!("advice set {key} is seeded by the migrations"))?;
            let settings = goal_settings(set.advice_text, j);
            let status = if j == 0 {
                GoalStatus::Active
            } else {
                GoalStatus::Paused
            };
            let saved = Timestamp(settings.start_date.midnight().assume_utc());
            let id = db::goals::insert_saved_at(
                &mut tx,
                patient.id,
                key,
                &settings,
                status,
                therapist_id,
                saved,
            )
            .await?;
            goal_ids.push(id.to_string());
        }
        let registered = robot_service::insert(&mut tx, patient.id, &format!("robota-{}", i + 1))
            .await
            .map_err(err)?;
        let (robot, token) = (registered.robot, registered.token);
        robots.push(DemoRobot {
            robot_id: robot.id.to_string(),
            name: robot.name,
            patient_id: patient.id.to_string(),
            token,
        });
        patients.push(DemoPatient {
            patient_id: patient.id.to_string(),
            display_name: patient.display_name,
            goal_ids,
            caregiver_linked,
        });
    }
    audit::record(
        &mut tx,
        Actor::System,
        Action::SeedDemo,
        None,
        Entity::Database,
        None,
    )
    .await
    .map_err(err)?;
    tx.commit().await?;
    Ok(Some(DemoCredentials {
        base_url: base_url.into(),
        staff,
        patients,
        robots,
    }))
}
