-- Every plan poll counts the goal's sessions since the patient's midnight; without this index
-- that count scanned every session log ever stored, and poll latency grew with the table
-- (docs/hardening.md, load).
CREATE INDEX session_logs_goal_started ON session_logs (goal_id, started_at);
