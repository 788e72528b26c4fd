//! The activity catalogue: options, each of one group and one variant (SPEC §2). The built-in
//! `prehab-rsi` catalogue has the 16 options of thesis Table 5.1; admins may add options.
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::features::{Group, Variant};

/// What the MDP needs to know about an option: its id, group and variant.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct OptionSpec {
    /// Option id, conventionally `<group>.<variant>`.
    pub id: String,
    /// Body-part group.
    pub group: Group,
    /// Standing or not.
    pub variant: Variant,
    /// Human-readable title.
    #[serde(default)]
    pub title: String,
    /// Instruction text for the patient.
    #[serde(default)]
    pub instructions: String,
}

impl OptionSpec {
    /// An option with an empty title and instructions.
    pub fn new(id: impl Into<String>, group: Group, variant: Variant) -> OptionSpec {
        OptionSpec {
            id: id.into(),
            group,
            variant,
            title: String::new(),
            instructions: String::new(),
        }
    }
}

/// A validated list of options (non-empty, unique ids).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Catalogue {
    options: Vec<OptionSpec>,
}

impl Catalogue {
    /// Validates and wraps `options`: at least one option, unique non-empty ids.
    pub fn new(options: Vec<OptionSpec>) -> Result<Catalogue> {
        if options.is_empty() {
            return Err(Error::invalid("catalogue", "has no options"));
        }
        for (i, o) in options.iter().enumerate() {
            if o.id.trim().is_empty() {
                return Err(Error::invalid(
                    "catalogue",
                    format!("option {i} has an empty id"),
                ));
            }
            if options[..i].iter().any(|p| p.id == o.id) {
                return Err(Error::invalid(
                    "catalogue",
                    format!("duplicate option id `{}`", o.id),
                ));
            }
        }
        Ok(Catalogue { options })
    }

    /// The built-in `prehab-rsi` catalogue: every group × variant, ids like `neck.standing`.
    pub fn prehab_rsi() -> Catalogue {
        let mut options = Vec::with_capacity(16);
        for g in Group::ALL {
            for v in Variant::ALL {
                let (title, instructions) = describe(g, v);
                options.push(OptionSpec {
                    id: format!("{}.{}", g.as_str(), v.as_str()),
                    group: g,
                    variant: v,
                    title,
                    instructions,
                });
            }
        }
        Catalogue { options }
    }

    /// All options in catalogue order.
    pub fn options(&self) -> &[OptionSpec] {
        &self.options
    }

    /// Number of options.
    pub fn len(&self) -> usize {
        self.options.len()
    }

    /// Always `false`: a catalogue has at least one option.
    pub fn is_empty(&self) -> bool {
        self.options.is_empty()
    }

    /// Position of an option by id, or [`Error::UnknownOption`].
    pub fn index_of(&self, id: &str) -> Result<usize> {
        self.options
            .iter()
            .position(|o| o.id == id)
            .ok_or_else(|| Error::UnknownOption(id.to_string()))
    }

    /// An option by id, or [`Error::UnknownOption`].
    pub fn get(&self, id: &str) -> Result<&OptionSpec> {
        self.index_of(id).map(|i| &self.options[i])
    }

    /// Groups that have at least one option, in SPEC order.
    pub fn groups(&self) -> Vec<Group> {
        Group::ALL
            .into_iter()
            .filter(|g| self.options.iter().any(|o| o.group == *g))
            .collect()
    }

    /// Variants that have at least one option, in SPEC order.
    pub fn variants(&self) -> Vec<Variant> {
        Variant::ALL
            .into_iter()
            .filter(|v| self.options.iter().any(|o| o.variant == *v))
            .collect()
    }

    /// The first option of a group and variant, if any.
    pub fn find(&self, group: Group, variant: Variant) -> Option<usize> {
        self.options
            .iter()
            .position(|o| o.group == group && o.variant == variant)
    }

    /// Whether every present group has every present variant. The exact planner's decomposition
    /// into a group part and a variant part needs this; the built-in catalogue and any extension
    /// of it satisfy it.
    pub fn is_product(&self) -> bool {
        self.groups()
            .iter()
            .all(|&g| self.variants().iter().all(|&v| self.find(g, v).is_some()))
    }
}

fn describe(g: Group, v: Variant) -> (String, String) {
    let (name, standing, seated) = match g {
        Group::Neck => (
            "Neck stretch",
            "Stand tall, tilt your head gently towards one shoulder, hold, then the other side.",
            "Sit upright, tilt your head gently towards one shoulder, hold, then the other side.",
        ),
        Group::Pecs => (
            "Chest opener",
            "Stand in a doorway, forearms on the frame, and lean forward until the chest stretches.",
            "Sit tall, clasp your hands behind your back and lift them gently to open the chest.",
        ),
        Group::Traps => (
            "Shoulder shrugs",
            "Stand with arms relaxed, lift your shoulders to your ears, hold, and let them drop.",
            "Sit with arms relaxed, lift your shoulders to your ears, hold, and let them drop.",
        ),
        Group::Wrists => (
            "Wrist stretch",
            "Stand, stretch one arm forward palm up and pull the fingers back with the other hand.",
            "Sit, rest your forearm on the table and bend the wrist slowly up and down.",
        ),
        Group::Back => (
            "Back extension",
            "Stand with hands on your lower back and lean back gently, then return upright.",
            "Lie on your back, hug your knees to your chest and rock gently.",
        ),
        Group::Hips => (
            "Hip flexor stretch",
            "Stand in a lunge, back knee soft, and push the hips forward gently.",
            "Lie on your back and pull one knee across your body, then the other.",
        ),
        Group::Hamstrings => (
            "Hamstring stretch",
            "Stand, put one heel on a low step and lean forward from the hips.",
            "Sit on the edge of a chair, one leg straight, and reach towards the toes.",
        ),
        Group::Toes => (
            "Toe raises",
            "Stand holding a chair, rise onto your toes and lower slowly.",
            "Sit, lift your toes while keeping the heels down, then press them down.",
        ),
    };
    let title = format!(
        "{name} ({})",
        if v == Variant::Standing {
            "standing"
        } else {
            "seated or lying"
        }
    );
    let instructions = if v == Variant::Standing {
        standing
    } else {
        seated
    };
    (title, instructions.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prehab_catalogue_has_sixteen_options_named_group_dot_variant() {
        let c = Catalogue::prehab_rsi();
        assert_eq!(c.len(), 16);
        assert_eq!(c.get("neck.standing").unwrap().group, Group::Neck);
        assert_eq!(
            c.get("toes.non_standing").unwrap().variant,
            Variant::NonStanding
        );
        assert!(c.options().iter().all(|o| !o.instructions.is_empty()));
        assert!(c.is_product());
    }

    #[test]
    fn unknown_option_is_a_typed_error() {
        let c = Catalogue::prehab_rsi();
        assert_eq!(
            c.get("elbow.standing").unwrap_err(),
            Error::UnknownOption("elbow.standing".into())
        );
    }

    #[test]
    fn extended_catalogue_may_share_group_and_variant() {
        let mut opts = Catalogue::prehab_rsi().options().to_vec();
        opts.push(OptionSpec::new(
            "back.standing.wall",
            Group::Back,
            Variant::Standing,
        ));
        let c = Catalogue::new(opts).unwrap();
        assert_eq!(c.len(), 17);
        assert!(c.is_product());
    }

    #[test]
    fn duplicate_ids_are_refused() {
        let o = OptionSpec::new("a", Group::Neck, Variant::Standing);
        assert!(Catalogue::new(vec![o.clone(), o]).is_err());
        assert!(Catalogue::new(vec![]).is_err());
    }
}
