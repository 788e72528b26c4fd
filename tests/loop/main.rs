//! End-to-end tests of the closed loop (issue 4): uploads → inference job → model version →
//! plan and reports, on real listeners (in-process and the real binary).
mod harness;
mod jobs;
mod plan;
mod replicas;
mod reports;
