//! End-to-end API tests: one binary, a module per feature.
