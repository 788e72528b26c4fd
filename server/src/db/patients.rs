//! Patients and their links to staff.
use serde::Serialize;
use sqlx::AnyConnection;

use crate::domain::{PatientId, Role, Timestamp, UserId};

/// A patient record.
#[derive(Debug, Clone, sqlx::FromRow, Serialize, utoipa::ToSchema)]
pub struct Patient {
    pub id: PatientId,
    pub display_name: String,
    pub date_of_birth: Option<String>,
    pub notes: String,
    pub timezone: String,
    pub archived_at: Option<Timestamp>,
    pub created_at: Timestamp,
    pub updated_at: Timestamp,
}

/// Fields of a new or edited patient.
#[derive(Debug, Clone)]
pub struct PatientFields {
    pub display_name: String,
    pub date_of_birth: Option<String>,
    pub notes: String,
    pub timezone: String,
}

const COLUMNS: &str = "p.id, p.display_name, p.date_of_birth, p.notes, p.timezone, p.archived_at, p.created_at, p.updated_at";

pub async fn insert(conn: &mut AnyConnection, f: &PatientFields) -> sqlx::Result<Patient> {
    let now = super::now();
    let p = Patient {
        id: PatientId::new(),
        display_name: f.display_name.clone(),
        date_of_birth: f.date_of_birth.clone(),
        notes: f.notes.clone(),
        timezone: f.timezone.clone(),
        archived_at: None,
        created_at: now,
        updated_at: now,
    };
    sqlx::query(
        "INSERT INTO patients (id, display_name, date_of_birth, notes, timezone, created_at, updated_at) \
         VALUES ($1, $2, $3, $4, $5, $6, $7)",
    )
    .bind(p.id)
    .bind(&p.display_name)
    .bind(&p.date_of_birth)
    .bind(&p.notes)
    .bind(&p.timezone)
    .bind(p.created_at)
    .bind(p.updated_at)
    .execute(conn)
    .await?;
    Ok(p)
}

pub async fn get(conn: &mut AnyConnection, id: PatientId) -> sqlx::Result<Option<Patient>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM patients p WHERE p.id = $1"
    )))
    .bind(id)
    .fetch_optional(conn)
    .await
}

/// All patients (for admins), archived ones only when asked.
pub async fn list_all(
    conn: &mut AnyConnection,
    include_archived: bool,
) -> sqlx::Result<Vec<Patient>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM patients p WHERE ($1 OR p.archived_at IS NULL) \
         ORDER BY p.display_name, p.id"
    )))
    .bind(include_archived)
    .fetch_all(conn)
    .await
}

/// The patients linked to a staff user.
pub async fn list_for_user(
    conn: &mut AnyConnection,
    user_id: UserId,
    include_archived: bool,
) -> sqlx::Result<Vec<Patient>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM patients p JOIN patient_staff l ON l.patient_id = p.id \
         WHERE l.user_id = $1 AND ($2 OR p.archived_at IS NULL) ORDER BY p.display_name, p.id"
    )))
    .bind(user_id)
    .bind(include_archived)
    .fetch_all(conn)
    .await
}

pub async fn update(
    conn: &mut AnyConnection,
    id: PatientId,
    f: &PatientFields,
) -> sqlx::Result<()> {
    sqlx::query(
        "UPDATE patients SET display_name = $1, date_of_birth = $2, notes = $3, timezone = $4, \
         updated_at = $5 WHERE id = $6",
    )
    .bind(&f.display_name)
    .bind(&f.date_of_birth)
    .bind(&f.notes)
    .bind(&f.timezone)
    .bind(super::now())
    .bind(id)
    .execute(conn)
    .await?;
    Ok(())
}

/// Archives (never deletes) a patient; true if it was live.
pub async fn archive(conn: &mut AnyConnection, id: PatientId) -> sqlx::Result<bool> {
    let now = super::now();
    let done = sqlx::query(
        "UPDATE patients SET archived_at = $1, updated_at = $2 WHERE id = $3 AND archived_at IS NULL",
    )
    .bind(now)
    .bind(now)
    .bind(id)
    .execute(conn)
    .await?;
    Ok(done.rows_affected() == 1)
}

pub async fn is_linked(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    user_id: UserId,
) -> sqlx::Result<bool> {
    let n: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM patient_staff WHERE patient_id = $1 AND user_id = $2",
    )
    .bind(patient_id)
    .bind(user_id)
    .fetch_one(conn)
    .await?;
    Ok(n > 0)
}

pub async fn link(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    user_id: UserId,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO patient_staff (patient_id, user_id, created_at) VALUES ($1, $2, $3) \
         ON CONFLICT (patient_id, user_id) DO NOTHING",
    )
    .bind(patient_id)
    .bind(user_id)
    .bind(super::now())
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn unlink(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    user_id: UserId,
) -> sqlx::Result<bool> {
    let done = sqlx::query("DELETE FROM patient_staff WHERE patient_id = $1 AND user_id = $2")
        .bind(patient_id)
        .bind(user_id)
        .execute(conn)
        .await?;
    Ok(done.rows_affected() == 1)
}

/// A staff member linked to a patient.
#[derive(Debug, Clone, sqlx::FromRow, Serialize, utoipa::ToSchema)]
pub struct LinkedStaff {
    pub user_id: UserId,
    pub username: String,
    pub display_name: String,
    pub role: Role,
    pub linked_at: Timestamp,
}

pub async fn list_staff(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> sqlx::Result<Vec<LinkedStaff>> {
    sqlx::query_as(
        "SELECT u.id AS user_id, u.username, u.display_name, u.role, l.created_at AS linked_at \
         FROM patient_staff l JOIN users u ON u.id = l.user_id WHERE l.patient_id = $1 \
         ORDER BY u.role, u.username",
    )
    .bind(patient_id)
    .fetch_all(conn)
    .await
}

/// One staff link: which user is linked to which patient, since when.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct StaffLink {
    pub patient_id: PatientId,
    pub user_id: UserId,
    pub linked_at: Timestamp,
}

/// Every link between patients and staff, by patient then user.
pub async fn list_all_links(conn: &mut AnyConnection) -> sqlx::Result<Vec<StaffLink>> {
    sqlx::query_as(
        "SELECT patient_id, user_id, created_at AS linked_at FROM patient_staff \
         ORDER BY patient_id, user_id",
    )
    .fetch_all(conn)
    .await
}
