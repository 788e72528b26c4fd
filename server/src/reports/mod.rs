//! Caregiver and therapist reports (SPEC §6): preferences, motivation, capability, model quality.
pub mod adherence;
pub mod capability;
pub mod preference;
