//! Identifier-like strings: activity option ids and usernames.
use std::fmt;

/// Option variants, in feature order.
pub const VARIANTS: [&str; 2] = ["standing", "non_standing"];

/// An activity option id `<group>.<variant>`, e.g. `back.standing`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct OptionId {
    id: String,
    split: usize,
}

impl OptionId {
    /// Parses `<group>.<variant>`: the group is lowercase letters, digits and `_`, the variant
    /// is `standing` or `non_standing`.
    pub fn parse(s: &str) -> Result<OptionId, String> {
        let (group, variant) = s
            .split_once('.')
            .ok_or_else(|| format!("option id `{s}` is not `<group>.<variant>`"))?;
        let group_ok = !group.is_empty()
            && group.len() <= 40
            && group
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
        if !group_ok {
            return Err(format!(
                "group `{group}` must be lowercase letters, digits or `_`"
            ));
        }
        if !VARIANTS.contains(&variant) {
            return Err(format!(
                "variant `{variant}` must be `standing` or `non_standing`"
            ));
        }
        Ok(OptionId {
            id: s.to_string(),
            split: group.len(),
        })
    }

    /// The body-part group.
    pub fn group(&self) -> &str {
        &self.id[..self.split]
    }

    /// `standing` or `non_standing`.
    pub fn variant(&self) -> &str {
        &self.id[self.split + 1..]
    }

    /// The whole id.
    pub fn as_str(&self) -> &str {
        &self.id
    }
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
    fn an_option_id_splits_into_group_and_variant() {
        let id = OptionId::parse("back.non_standing").unwrap();
        assert_eq!(id.group(), "back");
        assert_eq!(id.variant(), "non_standing");
    }

    #[test]
    fn an_option_id_without_a_known_variant_is_refused() {
        assert!(OptionId::parse("back.sitting").is_err());
        assert!(OptionId::parse("back").is_err());
        assert!(OptionId::parse("Back.standing").is_err());
        assert!(OptionId::parse(".standing").is_err());
    }

    #[test]
    fn a_username_is_lowercased_and_checked() {
        assert_eq!(Username::parse(" Alice ").unwrap().as_str(), "alice");
        assert!(Username::parse("a").is_err());
        assert!(Username::parse("al ice").is_err());
    }
}
