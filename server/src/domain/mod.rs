//! Domain newtypes parsed at the boundary, so handlers and the database see only valid values.
mod goal;
mod ids;
mod role;

pub use goal::{GoalSettings, GoalStatus};
pub use ids::{OptionId, Username};
pub use role::Role;
