//! RobOTA care server: the web service (REST API under `/api/v1`, dashboard pages) and the
//! per-patient inference jobs.
