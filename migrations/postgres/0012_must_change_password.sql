-- A password an admin was shown (a new user's one-time password) must be replaced by the user
-- at their first sign-in; until then their sign-ins issue no token and open no page.
ALTER TABLE users ADD COLUMN must_change_password BOOLEAN NOT NULL DEFAULT FALSE;
