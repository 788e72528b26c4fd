//! RobOTA care server: the web service (REST API under `/api/v1`, dashboard pages).
//!
//! `main.rs` only parses the command line; everything lives here so tests can build the
//! [`startup::Application`] in-process.
pub mod api;
pub mod auth;
pub mod cache;
pub mod charts;
pub mod commands;
pub mod config;
pub mod db;
pub mod demo;
pub mod demo_history;
pub mod domain;
pub mod error;
pub mod export;
pub mod extract;
pub mod inference;
pub mod ops;
pub mod pages;
pub mod plan;
pub mod reports;
pub mod routes;
pub mod service;
pub mod startup;
pub mod state;
pub mod to_postgres;

pub use config::Config;
pub use error::{ApiError, Result};
