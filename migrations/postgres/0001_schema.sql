-- RobOTA schema, version 1, for PostgreSQL: the tables and columns of ../0001_schema.sql (the
-- e2e suite checks both sets agree). Ids are UUID text, timestamps RFC 3339 UTC text. Where
-- SQLite differs: its INTEGER is 64-bit (BIGINT here), and the tables listed in their insertion
-- order (`ORDER BY rowid`) get SQLite's implicit `rowid` as an identity column.

CREATE TABLE users (
    id            TEXT PRIMARY KEY,
    username      TEXT NOT NULL UNIQUE,
    display_name  TEXT NOT NULL,
    role          TEXT NOT NULL CHECK (role IN ('admin', 'therapist', 'caregiver')),
    password_hash TEXT NOT NULL,
    disabled      BOOLEAN NOT NULL DEFAULT FALSE,
    created_at    TEXT NOT NULL
);

-- Personal API tokens of staff; only the SHA-256 of the token is kept.
CREATE TABLE api_tokens (
    id           TEXT PRIMARY KEY,
    user_id      TEXT NOT NULL REFERENCES users (id),
    name         TEXT NOT NULL,
    token_hash   TEXT NOT NULL UNIQUE,
    created_at   TEXT NOT NULL,
    last_used_at TEXT,
    revoked_at   TEXT
);
CREATE INDEX api_tokens_user ON api_tokens (user_id);

-- Browser sessions (cookie); the cookie value is kept hashed like a token.
CREATE TABLE web_sessions (
    token_hash TEXT PRIMARY KEY,
    user_id    TEXT NOT NULL REFERENCES users (id),
    csrf_token TEXT NOT NULL,
    created_at TEXT NOT NULL,
    expires_at TEXT NOT NULL
);
CREATE INDEX web_sessions_user ON web_sessions (user_id);

CREATE TABLE patients (
    id            TEXT PRIMARY KEY,
    display_name  TEXT NOT NULL,
    date_of_birth TEXT,
    notes         TEXT NOT NULL DEFAULT '',
    timezone      TEXT NOT NULL DEFAULT 'UTC',
    archived_at   TEXT,
    created_at    TEXT NOT NULL,
    updated_at    TEXT NOT NULL
);

-- Which therapists and caregivers may see which patient.
CREATE TABLE patient_staff (
    patient_id TEXT NOT NULL REFERENCES patients (id),
    user_id    TEXT NOT NULL REFERENCES users (id),
    created_at TEXT NOT NULL,
    PRIMARY KEY (patient_id, user_id)
);
CREATE INDEX patient_staff_user ON patient_staff (user_id);

-- Activity options; `body_group` and `variant` define the option's features (SPEC §3).
CREATE TABLE catalogue_options (
    catalogue    TEXT NOT NULL,
    id           TEXT NOT NULL,
    body_group   TEXT NOT NULL,
    variant      TEXT NOT NULL CHECK (variant IN ('standing', 'non_standing')),
    title        TEXT NOT NULL,
    instructions TEXT NOT NULL,
    media_url    TEXT,
    builtin      BOOLEAN NOT NULL DEFAULT FALSE,
    created_at   TEXT NOT NULL,
    rowid        BIGINT GENERATED ALWAYS AS IDENTITY,
    PRIMARY KEY (catalogue, id)
);

-- Advice sets (tasks) and the body-part groups each targets.
CREATE TABLE advice_sets (
    key          TEXT PRIMARY KEY,
    catalogue    TEXT NOT NULL,
    title        TEXT NOT NULL,
    advice_text  TEXT NOT NULL,
    builtin      BOOLEAN NOT NULL DEFAULT FALSE,
    created_by   TEXT REFERENCES users (id),
    created_at   TEXT NOT NULL
);
CREATE TABLE advice_set_groups (
    advice_set TEXT NOT NULL REFERENCES advice_sets (key),
    body_group TEXT NOT NULL,
    PRIMARY KEY (advice_set, body_group)
);

-- A goal and its versions. The advice set is fixed for the life of a goal (it is the task of
-- every session run under it); everything else changes by adding a version.
CREATE TABLE goals (
    id              TEXT PRIMARY KEY,
    patient_id      TEXT NOT NULL REFERENCES patients (id),
    advice_set      TEXT NOT NULL REFERENCES advice_sets (key),
    current_version BIGINT NOT NULL,
    status          TEXT NOT NULL CHECK (status IN ('active', 'paused', 'achieved', 'cancelled')),
    created_at      TEXT NOT NULL,
    updated_at      TEXT NOT NULL
);
CREATE INDEX goals_patient ON goals (patient_id);

CREATE TABLE goal_versions (
    goal_id          TEXT NOT NULL REFERENCES goals (id),
    version          BIGINT NOT NULL,
    advice_text      TEXT NOT NULL,
    sessions_per_day BIGINT NOT NULL,
    session_length_s DOUBLE PRECISION NOT NULL,
    break_time_s     DOUBLE PRECISION NOT NULL,
    start_date       TEXT NOT NULL,
    end_date         TEXT,
    priority         BIGINT NOT NULL,
    status           TEXT NOT NULL,
    created_by       TEXT NOT NULL REFERENCES users (id),
    created_at       TEXT NOT NULL,
    PRIMARY KEY (goal_id, version)
);

CREATE TABLE robots (
    id              TEXT PRIMARY KEY,
    patient_id      TEXT NOT NULL REFERENCES patients (id),
    name            TEXT NOT NULL,
    token_hash      TEXT NOT NULL UNIQUE,
    created_at      TEXT NOT NULL,
    revoked_at      TEXT,
    last_seen_at    TEXT,
    agent_version   TEXT,
    plan_version    BIGINT,
    queued_sessions BIGINT
);
CREATE INDEX robots_patient ON robots (patient_id);

-- Uploaded session logs. `upload_seq` orders a patient's sessions as they arrived.
CREATE TABLE session_logs (
    id           TEXT PRIMARY KEY,
    upload_seq   BIGINT NOT NULL UNIQUE,
    patient_id   TEXT NOT NULL REFERENCES patients (id),
    robot_id     TEXT NOT NULL REFERENCES robots (id),
    goal_id      TEXT NOT NULL REFERENCES goals (id),
    goal_version BIGINT NOT NULL,
    advice_set   TEXT NOT NULL REFERENCES advice_sets (key),
    plan_version BIGINT NOT NULL,
    started_at   TEXT NOT NULL,
    ended_at     TEXT NOT NULL,
    end_reason   TEXT NOT NULL CHECK (end_reason IN ('time_budget', 'patient_stopped', 'aborted')),
    received_at  TEXT NOT NULL,
    FOREIGN KEY (goal_id, goal_version) REFERENCES goal_versions (goal_id, version)
);
CREATE INDEX session_logs_patient ON session_logs (patient_id, upload_seq);

CREATE TABLE session_activities (
    session_id TEXT NOT NULL REFERENCES session_logs (id),
    idx        BIGINT NOT NULL,
    option_id  TEXT NOT NULL,
    started_at TEXT NOT NULL,
    duration_s DOUBLE PRECISION NOT NULL,
    PRIMARY KEY (session_id, idx)
);

CREATE TABLE session_events (
    session_id TEXT NOT NULL REFERENCES session_logs (id),
    idx        BIGINT NOT NULL,
    kind       TEXT NOT NULL,
    at         TEXT NOT NULL,
    PRIMARY KEY (session_id, idx)
);

-- Who read or changed what patient data, and when.
CREATE TABLE audit_log (
    id         TEXT PRIMARY KEY,
    at         TEXT NOT NULL,
    actor_kind TEXT NOT NULL CHECK (actor_kind IN ('user', 'robot', 'system')),
    actor_id   TEXT,
    action     TEXT NOT NULL,
    patient_id TEXT,
    entity     TEXT NOT NULL,
    entity_id  TEXT,
    rowid      BIGINT GENERATED ALWAYS AS IDENTITY
);
CREATE INDEX audit_log_patient ON audit_log (patient_id, at);
