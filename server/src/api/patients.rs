//! `/patients`: patient records (create, read, update, archive; never deleted) and their links
//! to staff.
use axum::Router;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::routing::{delete, get, post};
use serde::Deserialize;

use crate::auth::Staff;
use crate::auth::access::{PatientAction, authorize_patient};
use crate::db;
use crate::db::audit::Actor;
use crate::db::patients::{LinkedStaff, Patient, PatientFields};
use crate::domain::Role;
use crate::error::{ApiError, Result};
use crate::extract::ApiJson;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients", get(list_patients).post(create_patient))
        .route(
            "/patients/{patient_id}",
            get(get_patient).patch(update_patient),
        )
        .route("/patients/{patient_id}/archive", post(archive_patient))
        .route(
            "/patients/{patient_id}/staff",
            get(list_patient_staff).post(link_staff),
        )
        .route(
            "/patients/{patient_id}/staff/{user_id}",
            delete(unlink_staff),
        )
}

#[derive(Debug, Deserialize, utoipa::IntoParams)]
pub struct ListQuery {
    /// Include archived patients.
    #[serde(default)]
    pub archived: bool,
}

#[utoipa::path(get, path = "/api/v1/patients", tag = "patients", params(ListQuery),
    responses((status = 200, body = [Patient], description = "admins: all; others: linked patients")))]
pub async fn list_patients(
    State(state): State<AppState>,
    Staff(user): Staff,
    Query(q): Query<ListQuery>,
) -> Result<ApiJson<Vec<Patient>>> {
    let mut conn = state.db.acquire().await?;
    let patients = if user.role() == Role::Admin {
        db::patients::list_all(&mut conn, q.archived).await?
    } else {
        db::patients::list_for_user(&mut conn, &user.id, q.archived).await?
    };
    db::audit::record(
        &mut conn,
        Actor::User(&user.id),
        "list",
        None,
        "patient",
        None,
    )
    .await?;
    Ok(ApiJson(patients))
}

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

fn check_fields(f: PatientFields) -> Result<PatientFields> {
    let display_name = f.display_name.trim().to_string();
    if display_name.is_empty() || display_name.len() > 200 {
        return Err(ApiError::invalid(
            "display_name",
            "display name must be 1-200 characters",
        ));
    }
    if let Some(dob) = &f.date_of_birth {
        let fmt = time::macros::format_description!("[year]-[month]-[day]");
        let date = time::Date::parse(dob, fmt)
            .map_err(|_| ApiError::invalid("date_of_birth", "date of birth must be YYYY-MM-DD"))?;
        if date > time::OffsetDateTime::now_utc().date() {
            return Err(ApiError::invalid(
                "date_of_birth",
                "date of birth is in the future",
            ));
        }
    }
    if f.notes.len() > 10_000 {
        return Err(ApiError::invalid(
            "notes",
            "notes are longer than 10000 bytes",
        ));
    }
    let tz_ok = !f.timezone.is_empty()
        && f.timezone.len() <= 64
        && f.timezone
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "/_+-".contains(c));
    if !tz_ok {
        return Err(ApiError::invalid(
            "timezone",
            "timezone must be an IANA name such as Europe/Amsterdam",
        ));
    }
    Ok(PatientFields { display_name, ..f })
}

#[utoipa::path(post, path = "/api/v1/patients", tag = "patients", request_body = CreatePatient,
    responses((status = 201, body = Patient, description = "admins and therapists; a therapist is linked to the new patient"), (status = 403)))]
pub async fn create_patient(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiJson(req): ApiJson<CreatePatient>,
) -> Result<(StatusCode, ApiJson<Patient>)> {
    if !matches!(user.role(), Role::Admin | Role::Therapist) {
        return Err(ApiError::forbidden(
            "only admins and therapists add patients",
        ));
    }
    let fields = check_fields(PatientFields {
        display_name: req.display_name,
        date_of_birth: req.date_of_birth,
        notes: req.notes.unwrap_or_default(),
        timezone: req.timezone.unwrap_or_else(|| "UTC".into()),
    })?;
    let mut tx = db::begin_write(&state.db).await?;
    let patient = db::patients::insert(&mut tx, &fields).await?;
    if user.role() == Role::Therapist {
        db::patients::link(&mut tx, &patient.id, &user.id).await?;
    }
    db::audit::record(
        &mut tx,
        Actor::User(&user.id),
        "create",
        Some(&patient.id),
        "patient",
        Some(&patient.id),
    )
    .await?;
    tx.commit().await?;
    Ok((StatusCode::CREATED, ApiJson(patient)))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}", tag = "patients",
    responses((status = 200, body = Patient), (status = 404, description = "unknown or not linked")))]
pub async fn get_patient(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<Patient>> {
    let mut conn = state.db.acquire().await?;
    let patient =
        authorize_patient(&mut conn, &user, &patient_id, PatientAction::ReadRecord).await?;
    db::audit::record(
        &mut conn,
        Actor::User(&user.id),
        "read",
        Some(&patient.id),
        "patient",
        Some(&patient.id),
    )
    .await?;
    Ok(ApiJson(patient))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UpdatePatient {
    #[serde(default)]
    pub display_name: Option<String>,
    /// `YYYY-MM-DD`; `null` keeps the stored value.
    #[serde(default)]
    pub date_of_birth: Option<String>,
    #[serde(default)]
    pub notes: Option<String>,
    #[serde(default)]
    pub timezone: Option<String>,
}

#[utoipa::path(patch, path = "/api/v1/patients/{patient_id}", tag = "patients", request_body = UpdatePatient,
    responses((status = 200, body = Patient, description = "admins and linked therapists"), (status = 403), (status = 404)))]
pub async fn update_patient(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
    ApiJson(req): ApiJson<UpdatePatient>,
) -> Result<ApiJson<Patient>> {
    let mut tx = db::begin_write(&state.db).await?;
    let old = authorize_patient(&mut tx, &user, &patient_id, PatientAction::EditRecord).await?;
    let fields = check_fields(PatientFields {
        display_name: req.display_name.unwrap_or(old.display_name),
        date_of_birth: req.date_of_birth.or(old.date_of_birth),
        notes: req.notes.unwrap_or(old.notes),
        timezone: req.timezone.unwrap_or(old.timezone),
    })?;
    db::patients::update(&mut tx, &patient_id, &fields).await?;
    db::audit::record(
        &mut tx,
        Actor::User(&user.id),
        "update",
        Some(&patient_id),
        "patient",
        Some(&patient_id),
    )
    .await?;
    let patient = db::patients::get(&mut tx, &patient_id)
        .await?
        .ok_or(ApiError::NotFound)?;
    tx.commit().await?;
    Ok(ApiJson(patient))
}

#[utoipa::path(post, path = "/api/v1/patients/{patient_id}/archive", tag = "patients",
    responses((status = 200, body = Patient, description = "admins and linked therapists; data is kept"), (status = 403), (status = 404)))]
pub async fn archive_patient(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<Patient>> {
    let mut tx = db::begin_write(&state.db).await?;
    authorize_patient(&mut tx, &user, &patient_id, PatientAction::EditRecord).await?;
    db::patients::archive(&mut tx, &patient_id).await?;
    db::audit::record(
        &mut tx,
        Actor::User(&user.id),
        "archive",
        Some(&patient_id),
        "patient",
        Some(&patient_id),
    )
    .await?;
    let patient = db::patients::get(&mut tx, &patient_id)
        .await?
        .ok_or(ApiError::NotFound)?;
    tx.commit().await?;
    Ok(ApiJson(patient))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/staff", tag = "patients",
    responses((status = 200, body = [LinkedStaff]), (status = 404)))]
pub async fn list_patient_staff(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<Vec<LinkedStaff>>> {
    let mut conn = state.db.acquire().await?;
    authorize_patient(&mut conn, &user, &patient_id, PatientAction::ReadRecord).await?;
    db::audit::record(
        &mut conn,
        Actor::User(&user.id),
        "read",
        Some(&patient_id),
        "patient_staff",
        None,
    )
    .await?;
    Ok(ApiJson(
        db::patients::list_staff(&mut conn, &patient_id).await?,
    ))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LinkStaff {
    pub user_id: String,
}

#[utoipa::path(post, path = "/api/v1/patients/{patient_id}/staff", tag = "patients", request_body = LinkStaff,
    responses((status = 200, body = [LinkedStaff], description = "admins only"), (status = 403), (status = 404)))]
pub async fn link_staff(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
    ApiJson(req): ApiJson<LinkStaff>,
) -> Result<ApiJson<Vec<LinkedStaff>>> {
    let mut tx = db::begin_write(&state.db).await?;
    authorize_patient(&mut tx, &user, &patient_id, PatientAction::ManageLinks).await?;
    let target = db::users::find_by_id(&mut tx, &req.user_id)
        .await?
        .ok_or_else(|| ApiError::invalid("user_id", "no such user"))?;
    if target.role() == Role::Admin {
        return Err(ApiError::invalid(
            "user_id",
            "admins are not linked to patients",
        ));
    }
    db::patients::link(&mut tx, &patient_id, &target.id).await?;
    db::audit::record(
        &mut tx,
        Actor::User(&user.id),
        "link",
        Some(&patient_id),
        "patient_staff",
        Some(&target.id),
    )
    .await?;
    let staff = db::patients::list_staff(&mut tx, &patient_id).await?;
    tx.commit().await?;
    Ok(ApiJson(staff))
}

#[utoipa::path(delete, path = "/api/v1/patients/{patient_id}/staff/{user_id}", tag = "patients",
    responses((status = 204, description = "admins only"), (status = 403), (status = 404)))]
pub async fn unlink_staff(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path((patient_id, user_id)): Path<(String, String)>,
) -> Result<StatusCode> {
    let mut tx = db::begin_write(&state.db).await?;
    authorize_patient(&mut tx, &user, &patient_id, PatientAction::ManageLinks).await?;
    if !db::patients::unlink(&mut tx, &patient_id, &user_id).await? {
        return Err(ApiError::NotFound);
    }
    db::audit::record(
        &mut tx,
        Actor::User(&user.id),
        "unlink",
        Some(&patient_id),
        "patient_staff",
        Some(&user_id),
    )
    .await?;
    tx.commit().await?;
    Ok(StatusCode::NO_CONTENT)
}
