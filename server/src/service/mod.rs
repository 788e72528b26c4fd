//! The use cases, one module per feature: the floor every API handler and page stands on.
//!
//! A service function takes a connection (or the pool, when it writes and so runs its own
//! `BEGIN IMMEDIATE` transaction), an authorised [`PatientGuard`] (or the calling
//! [`crate::db::users::User`] for what is not one patient's data) and typed ids, and returns
//! typed domain values or an [`crate::error::ApiError`]. It checks the role rule for what it
//! does and writes its audit row itself. API handlers (`crate::api`) turn JSON into calls and
//! values into JSON; pages (`crate::pages`) turn forms into calls and values into templates;
//! neither holds SQL or decides access, and SQL lives only in `crate::db`.
//!
//! | module | use cases |
//! |---|---|
//! | [`patients`] | patient records, staff links |
//! | [`goals`] | goals and their versions |
//! | [`sessions`] | robot uploads (validation, idempotency, job queueing), staff reads |
//! | [`robots`] | registration, revocation, heartbeats |
//! | [`models`] | inference jobs and model versions |
//! | [`plan`] | the robot's poll and rankings, the staff view of the plan |
//! | [`reports`] | preference, motivation, capability and quality reports |
//! | [`teaching`] | which advice set's next session would teach the model most |
//! | [`adherence`] | planned and done sessions per day, by the goal versions in force |
//! | [`users`] | staff accounts and personal tokens |
//! | [`catalogue`] | catalogue options and advice sets |
//! | [`export`] | the clinical record as a FHIR R4 Bundle |
//! | [`audit`] | writing and listing the audit log |
//! | [`guard`] | who may touch which patient's data |
pub mod adherence;
pub mod audit;
pub mod catalogue;
pub mod drift;
pub mod export;
pub mod goals;
pub mod guard;
pub mod models;
pub mod patients;
pub mod plan;
pub mod reports;
pub mod robots;
pub mod sessions;
pub mod teaching;
pub mod users;

pub use guard::PatientGuard;
