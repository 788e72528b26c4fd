-- Warm Laplace posteriors (issue 14): each model version keeps its uncertainty's posterior mode
-- (α·θ and α·K per advice set), so that the next version's Newton search for its own mode
-- starts there rather than at the model, which the weak prior lets the mode lie far from. The
-- mode is unique, so the start changes how many steps it takes, not where it ends. NULL for
-- versions without an uncertainty and those stored before.
ALTER TABLE model_versions ADD COLUMN posterior_mode_json TEXT;
