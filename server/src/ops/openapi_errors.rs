//! Documents the error answers every operation can give, so that the OpenAPI document matches
//! what the server really sends (schemathesis checks it): 400/422 (a malformed or unacceptable
//! path, query or body), 401/403 (token missing, or of the wrong kind or role), 413/415 (on
//! operations with a body), 429 (login). Each is the
//! `ErrorBody` shape. Handlers' own annotations win: a code they document is left as it is.
use utoipa::Modify;
use utoipa::openapi::path::Operation;
use utoipa::openapi::schema::Ref;
use utoipa::openapi::{Content, OpenApi, RefOr, ResponseBuilder};

/// The `modifiers(&CommonErrors)` of `api::openapi::ApiDoc`.
pub struct CommonErrors;

/// Operations anyone may call (no 401).
const ANONYMOUS: &[&str] = &[
    "/api/v1/health",
    "/api/v1/openapi.json",
    "/api/v1/auth/login",
];

fn add(op: &mut Operation, code: &str, description: &str) {
    op.responses
        .responses
        .entry(code.to_string())
        .or_insert_with(|| {
            RefOr::T(
                ResponseBuilder::new()
                    .description(description)
                    .content(
                        "application/json",
                        Content::new(Some(Ref::from_schema_name("ErrorBody"))),
                    )
                    .build(),
            )
        });
}

impl Modify for CommonErrors {
    fn modify(&self, openapi: &mut OpenApi) {
        for (path, item) in openapi.paths.paths.iter_mut() {
            let anonymous = ANONYMOUS.contains(&path.as_str());
            for op in [
                &mut item.get,
                &mut item.post,
                &mut item.put,
                &mut item.patch,
                &mut item.delete,
            ]
            .into_iter()
            .flatten()
            {
                let has_body = op.request_body.is_some();
                let has_params = op.parameters.as_ref().is_some_and(|p| !p.is_empty());
                if has_body || has_params {
                    add(
                        op,
                        "400",
                        "malformed path, query or body; `field` names the culprit",
                    );
                    add(op, "422", "a value is not acceptable; `field` names it");
                }
                if !anonymous {
                    add(op, "401", "no or invalid token");
                    // Robot tokens off /robot/*, staff tokens on it, or a role that may not.
                    add(op, "403", "this token or role may not do this");
                }
                if has_body {
                    add(op, "413", "body larger than the configured cap");
                    add(op, "415", "the body is not JSON");
                }
                if path == "/api/v1/auth/login" {
                    add(op, "429", "too many failed logins");
                }
            }
        }
    }
}
