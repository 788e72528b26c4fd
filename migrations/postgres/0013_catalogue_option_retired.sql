-- Catalogue options can be retired: kept for history (old logs, reports, inference) but no
-- longer offered in plans and rankings. NULL: offered.
ALTER TABLE catalogue_options ADD COLUMN retired_at TEXT;

-- Before issue 13, an option of a group the engine's MDP does not define could be added, and
-- then every plan and inference job failed. Retire any such option stored before the fix.
UPDATE catalogue_options
SET retired_at = to_char(now() AT TIME ZONE 'UTC', 'YYYY-MM-DD"T"HH24:MI:SS') || '.000000000Z'
WHERE retired_at IS NULL
  AND body_group NOT IN ('neck', 'pecs', 'traps', 'wrists', 'back', 'hips', 'hamstrings', 'toes');
