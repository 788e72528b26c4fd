//! Caregiver and therapist reports (SPEC §6): preferences, motivation, capability, model quality.
pub mod adherence;
pub mod capability;
pub mod certainty;
pub mod drift;
pub mod preference;

use orirl::features::Group;

/// A group as the first words of "… exercises" ("wrist exercises", not "wrists exercises").
pub fn group_words(g: Group) -> &'static str {
    match g {
        Group::Neck => "neck",
        Group::Pecs => "chest",
        Group::Traps => "shoulder",
        Group::Wrists => "wrist",
        Group::Back => "back",
        Group::Hips => "hip",
        Group::Hamstrings => "hamstring",
        Group::Toes => "toe and foot",
    }
}

/// [`group_words`] of a group's stored name (the name itself when it is not an MDP group).
pub fn group_name_words(g: &str) -> String {
    Group::parse(g).map_or_else(|_| g.to_string(), |g| group_words(g).to_string())
}
