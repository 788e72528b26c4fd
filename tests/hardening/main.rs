//! Hardening checks (issue 7): the route list against the OpenAPI document, the authorisation
//! matrix over every route and caller, CSRF, session fixation, login brute force, secrets in
//! logs, audit rows for every read, security headers, and the operations endpoints.
mod audit;
mod connections;
mod logs;
mod matrix;
mod ops;
mod routes;
mod web;
