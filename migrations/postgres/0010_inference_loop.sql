-- Closing the loop (issue 4): inference jobs, model versions, published plan versions.

-- One row per inference job. At most one queued job per patient (coalescing): a new upload while a
-- job is queued adds nothing; one that arrives while a job runs queues exactly one more.
CREATE TABLE inference_jobs (
    id             TEXT PRIMARY KEY,
    patient_id     TEXT NOT NULL REFERENCES patients (id),
    state          TEXT NOT NULL CHECK (state IN ('queued', 'running', 'succeeded', 'failed')),
    reason         TEXT NOT NULL,
    requested_by   TEXT REFERENCES users (id),
    iteration      BIGINT NOT NULL DEFAULT 0,
    max_iterations BIGINT NOT NULL DEFAULT 0,
    attempts       BIGINT NOT NULL DEFAULT 0,
    error          TEXT,
    model_version  BIGINT,
    outcome        TEXT,
    created_at     TEXT NOT NULL,
    started_at     TEXT,
    finished_at    TEXT
);
CREATE UNIQUE INDEX inference_jobs_one_queued ON inference_jobs (patient_id) WHERE state = 'queued';
CREATE INDEX inference_jobs_patient ON inference_jobs (patient_id, created_at);
CREATE INDEX inference_jobs_state ON inference_jobs (state, created_at);

-- Learned models, kept forever. `result_json` is the engine's full result (θ by feature name,
-- K by advice set, per-iteration diagnostics); the other columns are what lists need.
CREATE TABLE model_versions (
    patient_id      TEXT NOT NULL REFERENCES patients (id),
    version         BIGINT NOT NULL,
    job_id          TEXT NOT NULL REFERENCES inference_jobs (id),
    estimator       TEXT NOT NULL,
    solver_status   TEXT NOT NULL,
    sessions_used   BIGINT NOT NULL,
    session_ids     TEXT NOT NULL,
    result_json     TEXT NOT NULL,
    prediction_json TEXT NOT NULL,
    shadow_json     TEXT NOT NULL,
    accepted        BOOLEAN NOT NULL,
    created_at      TEXT NOT NULL,
    PRIMARY KEY (patient_id, version)
);
CREATE UNIQUE INDEX model_versions_job ON model_versions (job_id);

-- The model each patient's rankings and reports use.
CREATE TABLE current_models (
    patient_id TEXT PRIMARY KEY REFERENCES patients (id),
    version    BIGINT NOT NULL,
    updated_at TEXT NOT NULL,
    FOREIGN KEY (patient_id, version) REFERENCES model_versions (patient_id, version)
);

-- Every plan published to a patient's robots. A new version whenever its content changes.
CREATE TABLE plan_versions (
    patient_id    TEXT NOT NULL REFERENCES patients (id),
    version       BIGINT NOT NULL,
    content_hash  TEXT NOT NULL,
    goal_id       TEXT REFERENCES goals (id),
    goal_version  BIGINT,
    model_version BIGINT,
    plan_json     TEXT NOT NULL,
    created_at    TEXT NOT NULL,
    PRIMARY KEY (patient_id, version)
);

ALTER TABLE robots ADD COLUMN plan_fetched_version BIGINT;
ALTER TABLE robots ADD COLUMN plan_fetched_at TEXT;
