//! End-to-end API tests on a real listener: one binary, a module per feature.
mod accounts;
mod adherence;
mod authz;
mod bench;
mod catalogue;
mod fields;
mod goal_pages;
mod goals;
mod job_times;
mod meta;
mod pages;
mod patient_pages;
mod patients;
mod restart;
mod robots;
mod sessions;
mod staff;
