//! Robot registration and revocation from the patient page: `POST /patients/{id}/robots` shows
//! the new robot's token once; `POST /robots/{id}/revoke` stops it. Both call the robots service,
//! as the API does, so only the roles the API allows may do them.
use askama::Template;
use axum::extract::State;
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::post;
use axum::{Form, Router};
use serde::Deserialize;

use super::layout::{Nav, PagePath, require_csrf};
use super::{HtmlTemplate, PageError};
use crate::auth::web::PageUser;
use crate::db::robots::Robot;
use crate::domain::{PatientId, RobotId};
use crate::service::robots as service;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients/{patient_id}/robots", post(register_robot))
        .route("/robots/{robot_id}/revoke", post(revoke_robot))
}

#[derive(Deserialize)]
struct RegisterForm {
    #[serde(default)]
    csrf: String,
    #[serde(default)]
    name: String,
}

#[derive(Template)]
#[template(path = "robot_token.html")]
struct TokenPage {
    title: String,
    nav: Nav,
    robot: Robot,
    token: String,
}

async fn register_robot(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
    Form(form): Form<RegisterForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let reg = service::register(&state.db, &user.user, patient_id, &form.name).await?;
    let page = TokenPage {
        title: format!("Robot {} registered", reg.robot.name),
        nav: Nav::from(&user),
        robot: reg.robot,
        token: reg.token,
    };
    // The token is a secret shown once: keep it out of caches and history restores.
    Ok((
        [(axum::http::header::CACHE_CONTROL, "no-store")],
        HtmlTemplate(page),
    )
        .into_response())
}

#[derive(Deserialize)]
struct RevokeForm {
    #[serde(default)]
    csrf: String,
}

async fn revoke_robot(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(robot_id): PagePath<RobotId>,
    Form(form): Form<RevokeForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let robot = service::revoke(&state.db, &user.user, robot_id).await?;
    Ok(Redirect::to(&format!("/patients/{}#robots", robot.patient_id)).into_response())
}
