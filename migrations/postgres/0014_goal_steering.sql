-- Each goal version says how its advice weighs in the robot's rankings (issue 12, SPEC §5):
-- `advised_first` puts the best option of each target group among the first three, `preference`
-- keeps the model's order alone. Existing goals get the default.
ALTER TABLE goal_versions ADD COLUMN steering TEXT NOT NULL DEFAULT 'advised_first'
    CHECK (steering IN ('advised_first', 'preference'));
