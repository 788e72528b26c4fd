//! Identifiers: the typed ids of stored records (a patient's id is a [`PatientId`], never a
//! bare string), activity option ids and usernames.
//!
//! Record ids are UUIDs stored as hyphenated text, so the database and the wire keep the form
//! they always had; a path segment that is not a UUID names no record (404, see
//! [`crate::extract::ApiPath`]).
use std::fmt;
use std::str::FromStr;

use orirl::features::{Group, Variant};

use uuid::Uuid;

/// Declares a UUID newtype that serialises, binds and parses as hyphenated text.
macro_rules! record_id {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(
            Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord,
            serde::Serialize, serde::Deserialize, utoipa::ToSchema,
        )]
        #[serde(transparent)]
        pub struct $name(pub Uuid);

        impl $name {
            /// A fresh random id.
            pub fn new() -> Self {
                $name(Uuid::new_v4())
            }
        }

        impl Default for $name {
            fn default() -> Self {
                Self::new()
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                fmt::Display::fmt(&self.0.hyphenated(), f)
            }
        }

        impl FromStr for $name {
            type Err = uuid::Error;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                Uuid::parse_str(s).map($name)
            }
        }

        impl From<Uuid> for $name {
            fn from(u: Uuid) -> Self {
                $name(u)
            }
        }

        $crate::domain::stored::stored_as_text!(
            $name,
            |id| id.0.hyphenated().to_string(),
            |s: &str| s.parse::<$name>()
        );
    };
}

record_id!(
    /// A patient.
    PatientId
);
record_id!(
    /// A goal (all its versions share it).
    GoalId
);
record_id!(
    /// An uploaded session (chosen by the robot, unique across the clinic).
    SessionId
);
record_id!(
    /// A registered robot.
    RobotId
);
record_id!(
    /// An inference job.
    JobId
);
record_id!(
    /// A staff user.
    UserId
);
record_id!(
    /// A personal API token (its id, not its secret).
    TokenId
);
record_id!(
    /// A form's one-time submission key: a fresh one each time a form is shown, so that
    /// submitting the same form twice saves once.
    SubmissionKey
);

/// Declares a string key newtype for names chosen by people (catalogue names, advice set keys).
macro_rules! name_key {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(
            Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord,
            serde::Serialize, serde::Deserialize, sqlx::Type,
        )]
        #[serde(transparent)]
        #[sqlx(transparent)]
        pub struct $name(pub String);

        impl $name {
            /// The key as text.
            pub fn as_str(&self) -> &str {
                &self.0
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(&self.0)
            }
        }
    };
}

name_key!(
    /// A catalogue's name (`prehab-rsi`).
    CatalogueName
);
name_key!(
    /// An advice set's key.
    AdviceSetKey
);

/// An activity option id: `<group>.<variant>` (the built-in options, `back.standing`) or
/// `<group>.<variant>.<name>` (options a clinic adds, `back.standing.wall`). The group and the
/// variant are ones the engine's MDP defines (`orirl`'s `Group::ALL`, `Variant::ALL`), so the
/// id alone says how the option is ranked and learned from; the name is 1-40 lowercase
/// letters, digits or `_`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct OptionId {
    id: String,
    group: Group,
    variant: Variant,
}

impl OptionId {
    /// Parses `<group>.<variant>[.<name>]`.
    pub fn parse(s: &str) -> Result<OptionId, String> {
        let mut parts = s.splitn(3, '.');
        let (group, variant, name) = (parts.next().unwrap_or(""), parts.next(), parts.next());
        let variant = variant.ok_or_else(|| {
            format!("option id `{s}` is not `<group>.<variant>` or `<group>.<variant>.<name>`")
        })?;
        let group = Group::parse(group).map_err(|_| {
            format!(
                "`{group}` is not a body-part group of the catalogue ({})",
                group_names()
            )
        })?;
        let variant = Variant::parse(variant)
            .map_err(|_| format!("variant `{variant}` must be `standing` or `non_standing`"))?;
        if let Some(name) = name {
            let ok = (1..=40).contains(&name.len())
                && name
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
            if !ok {
                return Err(format!(
                    "name `{name}` must be 1-40 lowercase letters, digits or `_`"
                ));
            }
        }
        Ok(OptionId {
            id: s.to_string(),
            group,
            variant,
        })
    }

    /// The body-part group.
    pub fn group(&self) -> Group {
        self.group
    }

    /// Standing or not.
    pub fn variant(&self) -> Variant {
        self.variant
    }

    /// The whole id.
    pub fn as_str(&self) -> &str {
        &self.id
    }
}

/// The groups the engine's MDP defines, for messages: `neck, pecs, …`.
pub fn group_names() -> String {
    Group::ALL.map(Group::as_str).join(", ")
}

impl fmt::Display for OptionId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.id)
    }
}

/// A login name: 3–64 characters of lowercase letters, digits, `.`, `_`, `-`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Username(String);

impl Username {
    /// Parses and normalises (lowercases) a login name.
    pub fn parse(s: &str) -> Result<Username, String> {
        let s = s.trim().to_ascii_lowercase();
        let ok = (3..=64).contains(&s.len())
            && s.chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || "._-".contains(c));
        if ok {
            Ok(Username(s))
        } else {
            Err("username must be 3-64 characters of letters, digits, `.`, `_` or `-`".into())
        }
    }

    /// The normalised name.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_id_is_hyphenated_text_on_the_wire() {
        let id: PatientId = "00000000-0000-4000-8000-00000000002a".parse().unwrap();
        assert_eq!(id.to_string(), "00000000-0000-4000-8000-00000000002a");
        assert_eq!(
            serde_json::to_string(&id).unwrap(),
            "\"00000000-0000-4000-8000-00000000002a\""
        );
        assert!("not-a-uuid".parse::<PatientId>().is_err());
    }

    #[test]
    fn an_option_id_splits_into_group_and_variant() {
        let id = OptionId::parse("back.non_standing").unwrap();
        assert_eq!(id.group(), Group::Back);
        assert_eq!(id.variant(), Variant::NonStanding);
        let added = OptionId::parse("back.standing.wall_slide").unwrap();
        assert_eq!(
            (added.group(), added.variant()),
            (Group::Back, Variant::Standing)
        );
        assert_eq!(added.as_str(), "back.standing.wall_slide");
    }

    #[test]
    fn an_option_id_without_a_known_group_variant_or_name_is_refused() {
        assert!(OptionId::parse("back.sitting").is_err());
        assert!(OptionId::parse("back").is_err());
        assert!(OptionId::parse("Back.standing").is_err());
        assert!(OptionId::parse(".standing").is_err());
        assert!(OptionId::parse("elbows.standing").is_err());
        assert!(OptionId::parse("back.standing.").is_err());
        assert!(OptionId::parse("back.standing.Wall").is_err());
        assert!(OptionId::parse("back.standing.a.b").is_err());
    }

    #[test]
    fn a_username_is_lowercased_and_checked() {
        assert_eq!(Username::parse(" Alice ").unwrap().as_str(), "alice");
        assert!(Username::parse("a").is_err());
        assert!(Username::parse("al ice").is_err());
    }
}
