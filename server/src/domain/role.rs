//! Staff roles.
use serde::{Deserialize, Serialize};

/// What a staff user may do (SPEC §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Manages users and robots.
    Admin,
    /// Edits goals of their own patients.
    Therapist,
    /// Reads reports of their linked patients.
    Caregiver,
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Role {
    /// Parses `admin`, `therapist` or `caregiver`.
    pub fn parse(s: &str) -> Result<Role, String> {
        match s {
            "admin" => Ok(Role::Admin),
            "therapist" => Ok(Role::Therapist),
            "caregiver" => Ok(Role::Caregiver),
            other => Err(format!(
                "unknown role `{other}` (expected admin, therapist or caregiver)"
            )),
        }
    }

    /// The stored name.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Admin => "admin",
            Role::Therapist => "therapist",
            Role::Caregiver => "caregiver",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_role_round_trips_through_its_name() {
        for role in [Role::Admin, Role::Therapist, Role::Caregiver] {
            assert_eq!(Role::parse(role.as_str()), Ok(role));
        }
    }

    #[test]
    fn an_unknown_role_is_refused() {
        assert!(Role::parse("doctor").is_err());
    }
}
