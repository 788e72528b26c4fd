-- One-time submission keys (issue 12): every goal form carries a fresh key. The first submission
-- with a key stores what it saved; a resubmission of that key (back, then submit again) finds it
-- and saves nothing a second time.
CREATE TABLE submission_keys (
    user_id      TEXT NOT NULL REFERENCES users (id),
    key          TEXT NOT NULL,
    patient_id   TEXT NOT NULL REFERENCES patients (id),
    goal_id      TEXT NOT NULL REFERENCES goals (id),
    goal_version BIGINT NOT NULL,
    created_at   TEXT NOT NULL,
    PRIMARY KEY (user_id, key)
);
