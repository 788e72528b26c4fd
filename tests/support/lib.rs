//! Shared helpers for the end-to-end tests: spawning the real server on 127.0.0.1:0.
