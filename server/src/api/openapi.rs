//! `GET /api/v1/openapi.json`: the OpenAPI document, generated from the handlers' annotations.
use axum::Router;
use axum::routing::get;
use utoipa::OpenApi;

use super::*;
use crate::extract::ApiJson;
use crate::ops::openapi_errors::CommonErrors;
use crate::state::AppState;

#[derive(OpenApi)]
#[openapi(
    info(
        title = "RobOTA care server",
        description = "Staff API (personal bearer tokens `stf_…`) and robot protocol (robot tokens `rbt_…`, only on /api/v1/robot/*). Errors are `{error, message, field}`."
    ),
    paths(
        health,
        auth::login,
        auth::get_me,
        auth::change_password,
        auth::list_tokens,
        auth::create_token,
        auth::revoke_token,
        users::list_users,
        users::create_user,
        users::update_user,
        users::reset_password,
        patients::list_patients,
        patients::create_patient,
        patients::get_patient,
        patients::update_patient,
        patients::archive_patient,
        patients::list_patient_staff,
        patients::list_staff_history,
        patients::link_staff,
        patients::unlink_staff,
        catalogue::list_catalogues,
        catalogue::list_options,
        catalogue::create_option,
        catalogue::retire_option,
        advice_sets::list_advice_sets,
        advice_sets::get_advice_set,
        advice_sets::create_advice_set,
        goals::list_goals,
        goals::create_goal,
        goals::get_goal,
        goals::update_goal,
        goals::set_goal_status,
        goals::list_goal_versions,
        goals::get_goal_version,
        robots::list_patient_robots,
        robots::register_robot,
        robots::list_robots,
        robots::get_robot,
        robots::revoke_robot,
        sessions::list_sessions,
        sessions::get_session,
        audit::list_audit,
        robot::sessions::upload_session,
        robot::heartbeat::post_heartbeat,
        robot::heartbeat::get_robot_me,
        robot::plan::get_plan,
        robot::plan::post_rank,
        inference::request_inference,
        inference::get_job,
        inference::list_jobs,
        inference::list_models,
        inference::get_current_model,
        inference::get_model,
        teaching::next_advice,
        plans::get_patient_plan,
        fhir::get_patient_fhir,
        reports::get_preferences,
        reports::get_motivation,
        reports::get_capability,
        reports::get_quality,
        drift::get_drift,
        adherence::get_adherence,
        openapi_json,
    ),
    components(schemas(protocol_error::ErrorBodySchema)),
    modifiers(&CommonErrors)
)]
pub struct ApiDoc;

mod protocol_error {
    /// `{ "error": code, "message": words, "field": JSON path if one is to blame }`.
    #[derive(utoipa::ToSchema)]
    #[allow(dead_code)]
    #[schema(as = ErrorBody)]
    pub struct ErrorBodySchema {
        pub error: String,
        pub message: String,
        pub field: Option<String>,
    }
}

pub fn router() -> Router<AppState> {
    Router::new().route("/api/v1/openapi.json", get(openapi_json))
}

#[utoipa::path(get, path = "/api/v1/openapi.json", tag = "meta",
    responses((status = 200, description = "this document")))]
pub async fn openapi_json() -> ApiJson<utoipa::openapi::OpenApi> {
    ApiJson(ApiDoc::openapi())
}
