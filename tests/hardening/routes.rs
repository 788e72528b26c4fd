//! The route list, two ways: every `.route("…", get(…).post(…))` in the server's source (axum
//! has no route introspection, so the source is the only complete list), and the OpenAPI
//! document. The API routes of the two must be the same set, so a route added without its
//! `#[utoipa::path]` fails here, and the authorisation matrix (which walks the document) has
//! no blind spot.
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde_json::Value;

/// `(METHOD, path template)`, e.g. `("GET", "/api/v1/patients/{patient_id}")`.
pub type Route = (String, String);

const METHODS: &[&str] = &["get", "post", "put", "patch", "delete"];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("server source dir") {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Every route the server's source declares.
pub fn from_source() -> BTreeSet<Route> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../server/src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut routes = BTreeSet::new();
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        // Unit tests may build throwaway routers; only the code above them counts.
        let text = text.split("#[cfg(test)]").next().unwrap_or("");
        // Routes are declared with their whole paths (`api::router` merges, never nests).
        let mut rest = text;
        while let Some(at) = rest.find(".route(") {
            rest = &rest[at + ".route(".len()..];
            let args = balanced(rest);
            let Some(path) = first_string(args) else {
                continue;
            };
            for m in methods(args) {
                routes.insert((m.to_ascii_uppercase(), path.to_string()));
            }
        }
    }
    routes
}

/// The text up to the parenthesis closing the one just opened.
fn balanced(s: &str) -> &str {
    let mut depth = 1;
    for (i, c) in s.char_indices() {
        match c {
            '(' => depth += 1,
            ')' => {
                depth -= 1;
                if depth == 0 {
                    return &s[..i];
                }
            }
            _ => {}
        }
    }
    s
}

fn first_string(s: &str) -> Option<&str> {
    let start = s.find('"')? + 1;
    let end = start + s[start..].find('"')?;
    Some(&s[start..end])
}

/// Method-router calls in a `.route(…)` argument list: `get(` `.post(` `axum::routing::post(`.
fn methods(args: &str) -> Vec<&'static str> {
    let mut found = Vec::new();
    for m in METHODS {
        let pat = format!("{m}(");
        let mut from = 0;
        while let Some(i) = args[from..].find(&pat) {
            let at = from + i;
            let before = args[..at].chars().last();
            if before.is_none_or(|c| !(c.is_alphanumeric() || c == '_')) {
                found.push(*m);
            }
            from = at + pat.len();
        }
    }
    found
}

/// Every operation in the OpenAPI document.
pub fn from_doc(doc: &Value) -> BTreeSet<Route> {
    let mut routes = BTreeSet::new();
    for (path, item) in doc["paths"].as_object().expect("paths") {
        for m in METHODS {
            if item.get(*m).is_some() {
                routes.insert((m.to_ascii_uppercase(), path.clone()));
            }
        }
    }
    routes
}

/// API routes of the source (under `/api/`).
pub fn api_from_source() -> BTreeSet<Route> {
    from_source()
        .into_iter()
        .filter(|(_, p)| p.starts_with("/api/"))
        .collect()
}

/// Page and operations routes of the source (outside `/api/`).
pub fn pages_from_source() -> BTreeSet<Route> {
    from_source()
        .into_iter()
        .filter(|(_, p)| !p.starts_with("/api/"))
        .collect()
}

#[tokio::test]
async fn every_api_route_in_the_router_is_in_the_openapi_document_and_back() {
    let app = robota_e2e::spawn_app().await;
    let doc: Value = app
        .get_anonymous("/api/v1/openapi.json")
        .await
        .json()
        .await
        .unwrap();
    let documented = from_doc(&doc);
    let declared = api_from_source();
    assert!(
        declared.len() > 40,
        "the source scan found only {} routes",
        declared.len()
    );
    let undocumented: Vec<_> = declared.difference(&documented).collect();
    let phantom: Vec<_> = documented.difference(&declared).collect();
    assert!(
        undocumented.is_empty(),
        "routes missing from /api/v1/openapi.json: {undocumented:?}"
    );
    assert!(phantom.is_empty(), "documented but not routed: {phantom:?}");
}

#[tokio::test]
async fn every_declared_route_is_really_mounted() {
    // A route the scan found must answer something other than 404/405 to a bare request
    // (401, 303 to /login, 200 …): the scan reads the router the server actually builds.
    let app = robota_e2e::spawn_app().await;
    for (method, path) in from_source() {
        let url = app.url(&crate::matrix::fill_dummy(&path));
        let r = app
            .client
            .request(method.parse().unwrap(), url)
            .send()
            .await
            .unwrap();
        let s = r.status().as_u16();
        // A page whose dummy id does not exist may be 404 after the session check; anonymous
        // callers never get that far, so 404 means not mounted.
        assert!(s != 404 && s != 405, "{method} {path}: {s}");
    }
}
