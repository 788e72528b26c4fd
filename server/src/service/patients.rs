//! Patient records (create, read, edit, archive; never deleted) and their links to staff.
use serde::Deserialize;
use sqlx::{AnyConnection, AnyPool};

use super::PatientGuard;
use super::audit::{self, Actor};
use crate::auth::access::PatientAction;
use crate::cache::generation;
use crate::db;
use crate::db::patients::{LinkedStaff, Patient, PatientFields};
use crate::db::users::User;
use crate::domain::{Action, Entity, PatientId, Role, UserId, text};
use crate::error::{ApiError, Result};

/// A new patient, as the API and the form send it.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreatePatient {
    pub display_name: String,
    /// `YYYY-MM-DD`.
    #[serde(default)]
    pub date_of_birth: Option<String>,
    #[serde(default)]
    pub notes: Option<String>,
    /// IANA name such as `Europe/Amsterdam`; default `UTC`.
    #[serde(default)]
    pub timezone: Option<String>,
}

/// Changes to a patient record; absent fields keep their value.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UpdatePatient {
    #[serde(default)]
    pub display_name: Option<String>,
    /// `YYYY-MM-DD`; `null` keeps the stored value.
    #[serde(default)]
    pub date_of_birth: Option<String>,
    /// Removes the stored date of birth (when no `date_of_birth` is sent).
    #[serde(default)]
    pub clear_date_of_birth: bool,
    #[serde(default)]
    pub notes: Option<String>,
    #[serde(default)]
    pub timezone: Option<String>,
}

/// No patient was born before this day.
const EARLIEST_BIRTH: time::Date = time::macros::date!(1900 - 01 - 01);

/// Every problem with a record's fields, at most one per field, in form order: the form shows
/// them all, the API answers the first.
pub fn problems(f: &PatientFields) -> Vec<(&'static str, String)> {
    let mut out = vec![];
    let name = f.display_name.trim();
    if name.is_empty() || name.len() > 200 {
        out.push((
            "display_name",
            "display name must be 1-200 characters".into(),
        ));
    } else if let Err(m) = text::no_nul(name) {
        out.push(("display_name", m));
    }
    if let Some(dob) = &f.date_of_birth {
        let fmt = time::macros::format_description!("[year]-[month]-[day]");
        match time::Date::parse(dob, fmt) {
            Err(_) => out.push(("date_of_birth", "date of birth must be YYYY-MM-DD".into())),
            Ok(d) if d > time::OffsetDateTime::now_utc().date() => {
                out.push(("date_of_birth", "date of birth is in the future".into()));
            }
            Ok(d) if d < EARLIEST_BIRTH => {
                out.push(("date_of_birth", "date of birth is before 1900".into()));
            }
            Ok(_) => {}
        }
    }
    if let Err(m) = text::timezone(&f.timezone) {
        out.push(("timezone", m));
    }
    if f.notes.len() > 10_000 {
        out.push(("notes", "notes are longer than 10000 bytes".into()));
    } else if let Err(m) = text::no_nul(&f.notes) {
        out.push(("notes", m));
    }
    out
}

fn check_fields(f: PatientFields) -> Result<PatientFields> {
    if let Some((field, message)) = problems(&f).into_iter().next() {
        return Err(ApiError::invalid(field, message));
    }
    Ok(PatientFields {
        display_name: f.display_name.trim().to_string(),
        ..f
    })
}

impl CreatePatient {
    /// The new record's fields, with the defaults of what was left out (no notes, UTC).
    pub fn fields(&self) -> PatientFields {
        PatientFields {
            display_name: self.display_name.clone(),
            date_of_birth: self.date_of_birth.clone(),
            notes: self.notes.clone().unwrap_or_default(),
            timezone: self.timezone.clone().unwrap_or_else(|| "UTC".into()),
        }
    }
}

/// The caller's patients (admins: all; others: linked), archived ones only when asked.
pub async fn list(
    conn: &mut AnyConnection,
    caller: &User,
    include_archived: bool,
) -> Result<Vec<Patient>> {
    let patients = if caller.role == Role::Admin {
        db::patients::list_all(conn, include_archived).await?
    } else {
        db::patients::list_for_user(conn, caller.id, include_archived).await?
    };
    audit::record(
        conn,
        Actor::User(caller.id),
        Action::List,
        None,
        Entity::Patient,
        None,
    )
    .await?;
    Ok(patients)
}

/// Whether the caller's role may add patients (admins and therapists).
pub fn may_create(caller: &User) -> bool {
    matches!(caller.role, Role::Admin | Role::Therapist)
}

/// Adds a patient; a therapist who adds one is linked to it.
pub async fn create(pool: &AnyPool, caller: &User, req: CreatePatient) -> Result<Patient> {
    if !may_create(caller) {
        return Err(ApiError::forbidden(
            "only admins and therapists add patients",
        ));
    }
    let fields = check_fields(req.fields())?;
    let mut tx = db::begin_write(pool).await?;
    let patient = db::patients::insert(&mut tx, &fields).await?;
    if caller.role == Role::Therapist {
        db::patients::link(&mut tx, patient.id, caller.id).await?;
    }
    audit::record(
        &mut tx,
        Actor::User(caller.id),
        Action::Create,
        Some(patient.id),
        Entity::Patient,
        Some(patient.id.to_string()),
    )
    .await?;
    tx.commit().await?;
    Ok(patient)
}

/// The patient record.
pub async fn get(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<Patient> {
    let id = guard.patient_id();
    guard
        .read(
            conn,
            PatientAction::ReadRecord,
            Action::Read,
            Entity::Patient,
            Some(id.to_string()),
        )
        .await?;
    Ok(guard.patient()?.clone())
}

/// Edits the record (admins and linked therapists).
pub async fn update(
    pool: &AnyPool,
    caller: &User,
    id: PatientId,
    req: UpdatePatient,
) -> Result<Patient> {
    let (mut tx, guard) = PatientGuard::write(pool, caller, id, PatientAction::EditRecord).await?;
    let old = guard.patient()?.clone();
    let fields = check_fields(PatientFields {
        display_name: req.display_name.unwrap_or(old.display_name),
        date_of_birth: match (req.date_of_birth, req.clear_date_of_birth) {
            (Some(d), _) => Some(d),
            (None, true) => None,
            (None, false) => old.date_of_birth,
        },
        notes: req.notes.unwrap_or(old.notes),
        timezone: req.timezone.unwrap_or(old.timezone),
    })?;
    db::patients::update(&mut tx, id, &fields).await?;
    guard
        .audit(
            &mut tx,
            Action::Update,
            Entity::Patient,
            Some(id.to_string()),
        )
        .await?;
    let patient = db::patients::get(&mut tx, id)
        .await?
        .ok_or(ApiError::NotFound)?;
    generation::commit_patient(tx, id).await?;
    Ok(patient)
}

/// Archives the record (its data is kept; admins and linked therapists).
pub async fn archive(pool: &AnyPool, caller: &User, id: PatientId) -> Result<Patient> {
    let (mut tx, guard) = PatientGuard::write(pool, caller, id, PatientAction::EditRecord).await?;
    db::patients::archive(&mut tx, id).await?;
    guard
        .audit(
            &mut tx,
            Action::Archive,
            Entity::Patient,
            Some(id.to_string()),
        )
        .await?;
    let patient = db::patients::get(&mut tx, id)
        .await?
        .ok_or(ApiError::NotFound)?;
    generation::commit_patient(tx, id).await?;
    Ok(patient)
}

/// The staff linked to the patient.
pub async fn staff(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<Vec<LinkedStaff>> {
    guard
        .read(
            conn,
            PatientAction::ReadRecord,
            Action::Read,
            Entity::PatientStaff,
            None,
        )
        .await?;
    Ok(db::patients::list_staff(conn, guard.patient_id()).await?)
}

/// The patient's staff history, newest first: every link and unlink, and the account rows
/// (created, edited, password changed) of every user ever linked. This is how a patient's
/// therapists see that an admin made an account and gave it access (admins, linked staff).
pub async fn staff_history(
    conn: &mut AnyConnection,
    guard: &PatientGuard,
) -> Result<Vec<audit::AuditEntry>> {
    guard
        .read(
            conn,
            PatientAction::ReadRecord,
            Action::List,
            Entity::PatientStaff,
            None,
        )
        .await?;
    Ok(db::audit::staff_history(conn, guard.patient_id(), 1000).await?)
}

/// Links a therapist or caregiver to the patient (admins); returns the links.
pub async fn link(
    pool: &AnyPool,
    caller: &User,
    id: PatientId,
    user_id: UserId,
) -> Result<Vec<LinkedStaff>> {
    let (mut tx, guard) = PatientGuard::write(pool, caller, id, PatientAction::ManageLinks).await?;
    let target = db::users::find_by_id(&mut tx, user_id)
        .await?
        .ok_or_else(|| ApiError::invalid("user_id", "no such user"))?;
    if target.role == Role::Admin {
        return Err(ApiError::invalid(
            "user_id",
            "admins are not linked to patients",
        ));
    }
    db::patients::link(&mut tx, id, target.id).await?;
    guard
        .audit(
            &mut tx,
            Action::Link,
            Entity::PatientStaff,
            Some(target.id.to_string()),
        )
        .await?;
    let staff = db::patients::list_staff(&mut tx, id).await?;
    tx.commit().await?;
    Ok(staff)
}

/// Unlinks a staff member (admins); 404 when they were not linked.
pub async fn unlink(pool: &AnyPool, caller: &User, id: PatientId, user_id: UserId) -> Result<()> {
    let (mut tx, guard) = PatientGuard::write(pool, caller, id, PatientAction::ManageLinks).await?;
    if !db::patients::unlink(&mut tx, id, user_id).await? {
        return Err(ApiError::NotFound);
    }
    guard
        .audit(
            &mut tx,
            Action::Unlink,
            Entity::PatientStaff,
            Some(user_id.to_string()),
        )
        .await?;
    tx.commit().await?;
    Ok(())
}
