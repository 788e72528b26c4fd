-- Drift checks (issue 16): has the patient's behaviour changed recently? One row per model version
-- whose job ran the check; versions stored before this migration have none and read as "not
-- checked". `drift_json` is the engine's check (held-out NLL of the recent window against the whole
-- history, the contrasts that moved, the model of the sessions since the change) and `since_at`
-- when the changed behaviour began (the start of the first session of it), if it is significant.
CREATE TABLE model_drift (
    patient_id  TEXT NOT NULL,
    version     BIGINT NOT NULL,
    significant BOOLEAN NOT NULL,
    since_at    TEXT,
    drift_json  TEXT NOT NULL,
    PRIMARY KEY (patient_id, version),
    FOREIGN KEY (patient_id, version) REFERENCES model_versions (patient_id, version)
);
