//! The admin pages: `/admin/users` (accounts: create, disable, enable, reset password; and the
//! links between staff and patients), `/admin/robots` (every robot with its patient, last
//! contact and plan version) and `/admin/audit` (the audit log, filtered and paged). Admins
//! only: anyone else gets the 403 page. Every change is the same service call as the API's, so
//! it is checked and audited once.
use std::collections::HashMap;

use askama::Template;
use axum::extract::{Query, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Form, Router};
use serde::Deserialize;

use super::layout::{Errors, Nav, PagePath, field_error, require_csrf};
use super::overview::{RobotBadge, robot_badges};
use super::{HtmlTemplate, PageError};
use crate::auth::access::require_role;
use crate::auth::web::PageUser;
use crate::db::patients::Patient;
use crate::db::users::User;
use crate::domain::{Action, ActorKind, Entity, PatientId, Role, UserId};
use crate::service::audit::{self, AuditEntry, AuditSearch};
use crate::service::users::{self, UpdateUser};
use crate::service::{patients, robots};
use crate::state::AppState;

/// Audit entries per page.
const AUDIT_PAGE: i64 = 50;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/admin", get(|| async { Redirect::to("/admin/users") }))
        .route("/admin/users", get(list_users).post(create_user))
        .route("/admin/users/{user_id}/disable", post(disable_user))
        .route("/admin/users/{user_id}/enable", post(enable_user))
        .route(
            "/admin/users/{user_id}/reset-password",
            post(reset_password),
        )
        .route("/admin/links", post(link_staff))
        .route("/admin/links/remove", post(unlink_staff))
        .route("/admin/robots", get(list_robots))
        .route("/admin/audit", get(list_audit))
}

/// 403 unless the page user is an admin (checked before anything is read).
fn admin(user: &PageUser) -> Result<(), PageError> {
    Ok(require_role(&user.user, Role::Admin)?)
}

/// A staff account with the patients it is linked to.
pub struct UserRow {
    pub user: User,
    pub patients: Vec<(PatientId, String)>,
}

impl UserRow {
    pub fn role(&self) -> &'static str {
        self.user.role.as_str()
    }
    pub fn linkable(&self) -> bool {
        self.user.role != Role::Admin
    }
}

#[derive(Debug, Default, Deserialize)]
struct NewUserForm {
    #[serde(default)]
    csrf: String,
    #[serde(default)]
    username: String,
    #[serde(default)]
    display_name: String,
    #[serde(default)]
    role: String,
}

#[derive(Debug, Default, Deserialize)]
struct LinkForm {
    #[serde(default)]
    csrf: String,
    #[serde(default)]
    patient_id: String,
    #[serde(default)]
    user_id: String,
}

#[derive(Template)]
#[template(path = "admin_users.html")]
struct UsersPage {
    title: String,
    nav: Nav,
    me: UserId,
    rows: Vec<UserRow>,
    patients: Vec<Patient>,
    form: NewUserForm,
    errors: Errors,
    link: LinkForm,
    link_errors: Errors,
}

impl UsersPage {
    fn roles(&self) -> [(&'static str, &'static str); 3] {
        [
            ("therapist", "Therapist: edits goals of linked patients"),
            ("caregiver", "Caregiver: reads reports of linked patients"),
            ("admin", "Admin: manages users, robots and records"),
        ]
    }
    fn role_selected(&self, role: &str) -> bool {
        self.form.role == role
    }
    /// Accounts that can be linked to a patient (therapists and caregivers who may sign in).
    fn linkable(&self) -> impl Iterator<Item = &UserRow> {
        self.rows
            .iter()
            .filter(|r| r.linkable() && !r.user.disabled)
    }
}

async fn users_page(
    state: &AppState,
    user: &PageUser,
    form: NewUserForm,
    errors: Errors,
    link: LinkForm,
    link_errors: Errors,
) -> Result<UsersPage, PageError> {
    admin(user)?;
    let mut conn = state.db.acquire().await?;
    let accounts = users::list(&mut conn, &user.user).await?;
    let links = users::links(&mut conn, &user.user).await?;
    // Archived patients keep their links (and names here); only live ones take new links.
    let all = patients::list(&mut conn, &user.user, true).await?;
    let names: HashMap<PatientId, String> =
        all.iter().map(|p| (p.id, p.display_name.clone())).collect();
    let patients = all
        .into_iter()
        .filter(|p| p.archived_at.is_none())
        .collect();
    let rows = accounts
        .into_iter()
        .map(|u| {
            let patients = links
                .iter()
                .filter(|l| l.user_id == u.id)
                .filter_map(|l| Some((l.patient_id, names.get(&l.patient_id)?.clone())))
                .collect();
            UserRow { user: u, patients }
        })
        .collect();
    Ok(UsersPage {
        title: "Users".into(),
        nav: Nav::from(user),
        me: user.user.id,
        rows,
        patients,
        form,
        errors,
        link,
        link_errors,
    })
}

async fn list_users(
    State(state): State<AppState>,
    user: PageUser,
) -> Result<HtmlTemplate<UsersPage>, PageError> {
    let page = users_page(
        &state,
        &user,
        NewUserForm {
            role: "therapist".into(),
            ..Default::default()
        },
        Errors::default(),
        LinkForm::default(),
        Errors::default(),
    )
    .await?;
    Ok(HtmlTemplate(page))
}

/// The one-time password of a new or reset account, shown once.
#[derive(Template)]
#[template(path = "admin_password.html")]
struct PasswordPage {
    title: String,
    nav: Nav,
    account: User,
    password: String,
    created: bool,
}

fn password_page(user: &PageUser, account: User, password: String, created: bool) -> Response {
    let page = PasswordPage {
        title: format!("One-time password for {}", account.username),
        nav: Nav::from(user),
        account,
        password,
        created,
    };
    // A secret shown once: keep it out of caches and history restores.
    ([(header::CACHE_CONTROL, "no-store")], HtmlTemplate(page)).into_response()
}

async fn create_user(
    State(state): State<AppState>,
    user: PageUser,
    Form(form): Form<NewUserForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    admin(&user)?;
    let result = match Role::parse(&form.role) {
        Ok(role) => {
            let display = Some(form.display_name.trim()).filter(|s| !s.is_empty());
            users::create(&state.db, &user.user, &form.username, display, role)
                .await
                .map_err(field_error)
        }
        Err(message) => Err(Ok(("role".to_string(), message))),
    };
    match result {
        Ok((account, password)) => Ok(password_page(&user, account, password, true)),
        Err(e) => {
            let (field, message) = e?;
            let mut errors = Errors::default();
            errors.add(&field, &message);
            let page = users_page(
                &state,
                &user,
                form,
                errors,
                LinkForm::default(),
                Errors::default(),
            )
            .await?;
            Ok((StatusCode::UNPROCESSABLE_ENTITY, HtmlTemplate(page)).into_response())
        }
    }
}

#[derive(Deserialize)]
struct CsrfForm {
    #[serde(default)]
    csrf: String,
}

async fn set_disabled(
    state: &AppState,
    user: &PageUser,
    id: UserId,
    disabled: bool,
) -> Result<Response, PageError> {
    let mut conn = state.db.acquire().await?;
    let req = UpdateUser {
        display_name: None,
        disabled: Some(disabled),
    };
    users::update(&mut conn, &user.user, id, &req).await?;
    Ok(Redirect::to("/admin/users").into_response())
}

async fn disable_user(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(id): PagePath<UserId>,
    Form(form): Form<CsrfForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    set_disabled(&state, &user, id, true).await
}

async fn enable_user(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(id): PagePath<UserId>,
    Form(form): Form<CsrfForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    set_disabled(&state, &user, id, false).await
}

async fn reset_password(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(id): PagePath<UserId>,
    Form(form): Form<CsrfForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let (account, password) = users::reset_password(&state.db, &user.user, id).await?;
    Ok(password_page(&user, account, password, false))
}

/// The link form's ids, parsed; an id that names nothing is a message beside its field.
fn link_ids(form: &LinkForm) -> Result<(PatientId, UserId), (String, String)> {
    let patient = form
        .patient_id
        .parse()
        .map_err(|_| ("patient_id".to_string(), "choose a patient".to_string()))?;
    let user = form.user_id.parse().map_err(|_| {
        (
            "user_id".to_string(),
            "choose a therapist or caregiver".to_string(),
        )
    })?;
    Ok((patient, user))
}

async fn link_staff(
    State(state): State<AppState>,
    user: PageUser,
    Form(form): Form<LinkForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    admin(&user)?;
    let result = match link_ids(&form) {
        Ok((patient, staff)) => patients::link(&state.db, &user.user, patient, staff)
            .await
            .map(|_| ())
            .map_err(field_error),
        Err(e) => Err(Ok(e)),
    };
    match result {
        Ok(()) => Ok(Redirect::to("/admin/users#links").into_response()),
        Err(e) => {
            let (field, message) = e?;
            let mut link_errors = Errors::default();
            link_errors.add(&field, &message);
            let page = users_page(
                &state,
                &user,
                NewUserForm::default(),
                Errors::default(),
                form,
                link_errors,
            )
            .await?;
            Ok((StatusCode::UNPROCESSABLE_ENTITY, HtmlTemplate(page)).into_response())
        }
    }
}

async fn unlink_staff(
    State(state): State<AppState>,
    user: PageUser,
    Form(form): Form<LinkForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    admin(&user)?;
    let (patient, staff) = link_ids(&form).map_err(|_| PageError::NotFound)?;
    patients::unlink(&state.db, &user.user, patient, staff).await?;
    Ok(Redirect::to("/admin/users#links").into_response())
}

/// A robot row: its badge (state, plan freshness) and its patient.
pub struct RobotRow {
    pub badge: RobotBadge,
    pub patient: Patient,
    pub latest_plan: Option<i64>,
}

#[derive(Template)]
#[template(path = "admin_robots.html")]
struct RobotsPage {
    title: String,
    nav: Nav,
    rows: Vec<RobotRow>,
}

async fn list_robots(
    State(state): State<AppState>,
    user: PageUser,
) -> Result<HtmlTemplate<RobotsPage>, PageError> {
    admin(&user)?;
    let mut conn = state.db.acquire().await?;
    let now = time::OffsetDateTime::now_utc();
    let rows = robots::clinic(&mut conn, &user.user)
        .await?
        .into_iter()
        .filter_map(|r| {
            let badge = robot_badges(vec![r.robot], r.latest_plan, now).pop()?;
            Some(RobotRow {
                badge,
                patient: r.patient,
                latest_plan: r.latest_plan,
            })
        })
        .collect();
    Ok(HtmlTemplate(RobotsPage {
        title: "Robots".into(),
        nav: Nav::from(&user),
        rows,
    }))
}

#[derive(Debug, Default, Deserialize)]
struct AuditPageQuery {
    #[serde(flatten)]
    search: AuditSearch,
    #[serde(default)]
    page: Option<String>,
}

/// An audit entry in words.
pub struct AuditRow {
    pub at: String,
    pub actor: String,
    pub action: String,
    pub what: String,
    pub patient: Option<(PatientId, String)>,
}

/// A choice in a filter's select.
pub struct Choice {
    pub value: String,
    pub label: String,
}

#[derive(Template)]
#[template(path = "admin_audit.html")]
struct AuditPage {
    title: String,
    nav: Nav,
    search: AuditSearch,
    errors: Errors,
    rows: Vec<AuditRow>,
    actors: Vec<Choice>,
    patients: Vec<Choice>,
    actions: Vec<Choice>,
    page: i64,
    more: bool,
}

impl AuditPage {
    fn value<'a>(&self, v: &'a Option<String>) -> &'a str {
        v.as_deref().unwrap_or_default()
    }
    /// The link to page `n` with the same filters.
    fn page_link(&self, n: i64) -> String {
        let s = &self.search;
        let mut q: Vec<String> = [
            ("patient_id", &s.patient_id),
            ("actor_id", &s.actor_id),
            ("action", &s.action),
            ("from", &s.from),
            ("to", &s.to),
        ]
        .into_iter()
        .filter_map(|(k, v)| {
            let v = v.as_deref()?.trim();
            (!v.is_empty()).then(|| format!("{k}={}", query_escape(v)))
        })
        .collect();
        q.push(format!("page={n}"));
        format!("/admin/audit?{}", q.join("&"))
    }
}

/// Percent-encodes a query value (everything but unreserved characters).
fn query_escape(v: &str) -> String {
    v.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                (b as char).to_string()
            }
            _ => format!("%{b:02X}"),
        })
        .collect()
}

fn words(name: String) -> String {
    name.replace('_', " ")
}

async fn list_audit(
    State(state): State<AppState>,
    user: PageUser,
    Query(q): Query<AuditPageQuery>,
) -> Result<Response, PageError> {
    admin(&user)?;
    let page = q
        .page
        .as_deref()
        .and_then(|p| p.trim().parse::<i64>().ok())
        .unwrap_or(1)
        .clamp(1, 1_000_000);
    let mut conn = state.db.acquire().await?;
    let accounts = users::list(&mut conn, &user.user).await?;
    let all_robots = robots::list_all(&mut conn, &user.user).await?;
    let all_patients = patients::list(&mut conn, &user.user, true).await?;
    let mut errors = Errors::default();
    let found = audit::list(
        &mut conn,
        &user.user,
        &q.search,
        Some(AUDIT_PAGE + 1),
        Some((page - 1) * AUDIT_PAGE),
    )
    .await;
    let mut entries: Vec<AuditEntry> = match found {
        Ok(e) => e,
        Err(e) => {
            let (field, message) = field_error(e)?;
            errors.add(&field, &message);
            vec![]
        }
    };
    drop(conn);
    let more = entries.len() as i64 > AUDIT_PAGE;
    entries.truncate(AUDIT_PAGE as usize);

    let user_names: HashMap<String, String> = accounts
        .iter()
        .map(|u| {
            (
                u.id.to_string(),
                format!("{} ({})", u.display_name, u.role.as_str()),
            )
        })
        .collect();
    let robot_names: HashMap<String, String> = all_robots
        .iter()
        .map(|r| (r.id.to_string(), format!("robot “{}”", r.name)))
        .collect();
    let patient_names: HashMap<PatientId, String> = all_patients
        .iter()
        .map(|p| (p.id, p.display_name.clone()))
        .collect();
    let short = |id: &str| id.chars().take(8).collect::<String>();
    let rows = entries
        .into_iter()
        .map(|e| {
            let actor = match (e.actor_kind, e.actor_id.as_deref()) {
                (ActorKind::System, _) => "the server".to_string(),
                (ActorKind::User, Some(id)) => {
                    user_names.get(id).cloned().unwrap_or_else(|| short(id))
                }
                (ActorKind::Robot, Some(id)) => {
                    robot_names.get(id).cloned().unwrap_or_else(|| short(id))
                }
                (_, None) => "unknown".to_string(),
            };
            let target = e.entity_id.as_deref().map(|id| match e.entity {
                Entity::User | Entity::PatientStaff => {
                    user_names.get(id).cloned().unwrap_or_else(|| short(id))
                }
                Entity::Robot => robot_names.get(id).cloned().unwrap_or_else(|| short(id)),
                Entity::Patient => id
                    .parse()
                    .ok()
                    .and_then(|p: PatientId| patient_names.get(&p).cloned())
                    .unwrap_or_else(|| short(id)),
                _ => short(id),
            });
            AuditRow {
                at: format!("{} UTC", e.at.minute()),
                actor,
                action: words(e.action.name()),
                what: match target {
                    Some(t) => format!("{} · {t}", words(e.entity.name())),
                    None => words(e.entity.name()),
                },
                patient: e
                    .patient_id
                    .and_then(|p| Some((p, patient_names.get(&p)?.clone()))),
            }
        })
        .collect();
    let mut actors: Vec<Choice> = accounts
        .iter()
        .map(|u| Choice {
            value: u.id.to_string(),
            label: format!("{} ({})", u.display_name, u.role.as_str()),
        })
        .collect();
    actors.extend(all_robots.iter().map(|r| Choice {
        value: r.id.to_string(),
        label: format!(
            "robot “{}” · {}",
            r.name,
            patient_names.get(&r.patient_id).map_or("", String::as_str)
        ),
    }));
    let status = if errors.is_empty() {
        StatusCode::OK
    } else {
        StatusCode::UNPROCESSABLE_ENTITY
    };
    let page = AuditPage {
        title: "Audit log".into(),
        nav: Nav::from(&user),
        errors,
        rows,
        actors,
        patients: all_patients
            .iter()
            .map(|p| Choice {
                value: p.id.to_string(),
                label: p.display_name.clone(),
            })
            .collect(),
        actions: Action::ALL
            .iter()
            .map(|a| Choice {
                value: a.name(),
                label: words(a.name()),
            })
            .collect(),
        search: q.search,
        page,
        more,
    };
    Ok((status, HtmlTemplate(page)).into_response())
}
