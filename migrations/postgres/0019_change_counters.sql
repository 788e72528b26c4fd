-- Change counters (issue 15): every write to what a patient's plan is computed from, to the
-- catalogue, or to robot access moves its scope's counter, in the writing transaction, to the
-- next value of one clinic-wide sequence (`cache::generation`). A server whose database other
-- processes also write (PostgreSQL replicas; an API-only server beside a `server worker`) reads
-- the changes above the last it saw before answering from its caches, so a change committed
-- anywhere is seen on the next request.
-- Scopes: `catalogue`, `access`, and `patient:<id>`.
CREATE TABLE change_counters (
    scope   TEXT PRIMARY KEY,
    counter BIGINT NOT NULL
);
-- A sync reads the largest counter, then the rows above the last one it saw.
CREATE INDEX change_counters_by_counter ON change_counters (counter);
