-- Warm shadow refits (issue 14): each model version keeps the point its shadow candidate ended
-- at (θ, K, α and how many of the version's first sessions it learned from), so that the next
-- job's candidate, which learns from those sessions and more, starts there instead of at θ = 0.
-- NULL for versions without a candidate (a patient's first model) and those stored before.
ALTER TABLE model_versions ADD COLUMN shadow_candidate_json TEXT;
