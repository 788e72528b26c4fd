//! Which goal is today's: among the patient's active goals whose date range covers today, the
//! highest-priority one (a larger `priority` number is more important) that still has sessions left today; when every goal has had its sessions,
//! the highest-priority one (a willing patient may do more).
use time::Date;

/// What the choice needs to know about a goal.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalForToday<Id> {
    /// Goal id.
    pub id: Id,
    /// Larger number = more important (0–100, default 0).
    pub priority: i64,
    /// Sessions per day the goal asks for.
    pub sessions_per_day: i64,
    /// Sessions already done today under this goal.
    pub done_today: i64,
    /// First day the goal is active.
    pub starts_on: Date,
    /// Last day the goal is active, if bounded.
    pub ends_on: Option<Date>,
}

/// Today's goal among the active `goals`, or `None` when none covers `today`.
pub fn todays_goal<Id: Clone>(
    goals: &[GoalForToday<Id>],
    today: Date,
) -> Option<&GoalForToday<Id>> {
    let mut current: Vec<&GoalForToday<Id>> = goals
        .iter()
        .filter(|g| g.starts_on <= today && g.ends_on.is_none_or(|end| today <= end))
        .collect();
    // Stable sort: equal priorities keep the caller's order (creation order).
    current.sort_by_key(|g| std::cmp::Reverse(g.priority));
    current
        .iter()
        .find(|g| g.done_today < g.sessions_per_day)
        .or(current.first())
        .copied()
}

#[cfg(test)]
mod tests {
    use super::*;
    use time::macros::date;

    fn goal(id: u32, priority: i64, per_day: i64, done: i64) -> GoalForToday<u32> {
        GoalForToday {
            id,
            priority,
            sessions_per_day: per_day,
            done_today: done,
            starts_on: date!(2026 - 12 - 01),
            ends_on: Some(date!(2026 - 12 - 31)),
        }
    }

    #[test]
    fn the_most_important_goal_with_sessions_left_is_chosen() {
        let goals = [goal(1, 1, 2, 0), goal(2, 2, 2, 0)];
        assert_eq!(
            todays_goal(&goals, date!(2026 - 12 - 13)).map(|g| g.id),
            Some(2)
        );
    }

    #[test]
    fn a_goal_whose_sessions_are_done_gives_way() {
        let goals = [goal(1, 1, 2, 0), goal(2, 2, 2, 2)];
        assert_eq!(
            todays_goal(&goals, date!(2026 - 12 - 13)).map(|g| g.id),
            Some(1)
        );
    }

    #[test]
    fn when_all_are_done_the_most_important_stays() {
        let goals = [goal(1, 1, 1, 1), goal(2, 2, 2, 2)];
        assert_eq!(
            todays_goal(&goals, date!(2026 - 12 - 13)).map(|g| g.id),
            Some(2)
        );
    }

    #[test]
    fn goals_outside_their_dates_are_not_chosen() {
        let goals = [goal(1, 1, 2, 0)];
        assert_eq!(todays_goal(&goals, date!(2027 - 01 - 01)), None);
        assert_eq!(todays_goal(&goals, date!(2026 - 11 - 30)), None);
        let open = GoalForToday {
            ends_on: None,
            ..goal(3, 1, 1, 0)
        };
        assert!(todays_goal(&[open], date!(2030 - 01 - 01)).is_some());
    }
}
