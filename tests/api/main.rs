//! End-to-end API tests on a real listener: one binary, a module per feature.
mod accounts;
mod adherence;
mod authz;
mod bench;
mod catalogue;
mod fields;
mod goals;
mod meta;
mod pages;
mod patients;
mod restart;
mod robots;
mod sessions;
mod staff;
mod steering;
