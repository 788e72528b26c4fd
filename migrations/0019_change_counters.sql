-- Change counters (issue 15): every write to what a patient's plan is computed from, to the
-- catalogue, or to robot access moves its scope's counter in the writing transaction
-- (`cache::generation`). A server whose database other processes also write (PostgreSQL
-- replicas; an API-only server beside a `server worker`) checks its cached plans and robot
-- tokens against these rows, so a change committed anywhere is seen on the next request.
-- Scopes: `catalogue`, `access`, and `patient:<id>`.
CREATE TABLE change_counters (
    scope   TEXT PRIMARY KEY,
    counter INTEGER NOT NULL
);
