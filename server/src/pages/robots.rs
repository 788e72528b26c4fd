//! Robot registration and revocation from the patient page: `POST /patients/{id}/robots` shows
//! the new robot's token once; `POST /robots/{id}/revoke` stops it. Both go through the robots
//! API handlers, so only the roles the API allows may do them.
use askama::Template;
use axum::extract::{Path, State};
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::post;
use axum::{Form, Router};
use serde::Deserialize;

use super::patients::Nav;
use super::via_api::{args, body, require_csrf};
use super::{HtmlTemplate, PageError};
use crate::api::robots::{self as api, RegisterRobot};
use crate::auth::web::PageUser;
use crate::db::robots::Robot;
use crate::extract::ApiJson;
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
    Path(patient_id): Path<String>,
    Form(form): Form<RegisterForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let (s, staff, p) = args(&state, &user, patient_id);
    let req = RegisterRobot {
        name: form.name.trim().to_string(),
    };
    let (_, ApiJson(reg)) = api::register_robot(s, staff, p, ApiJson(req))
        .await
        .map_err(PageError::from)?;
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
    Path(robot_id): Path<String>,
    Form(form): Form<RevokeForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let (s, staff, p) = args(&state, &user, robot_id);
    let robot = body(api::revoke_robot(s, staff, p).await)?;
    Ok(Redirect::to(&format!("/patients/{}#robots", robot.patient_id)).into_response())
}
