//! The goal-settings validator (`server::domain::GoalSettings::parse`).
use std::cell::Cell;

use proptest::prelude::*;
use server::domain::GoalSettings;
use time::Date;

/// A date within ~270 years of 2023, or anywhere the type allows (year bounds).
fn date() -> impl Strategy<Value = Date> {
    prop_oneof![
        4 => (-100_000i32..100_000).prop_map(|d| 2_460_000 + d),
        1 => Date::MIN.to_julian_day()..=Date::MAX.to_julian_day(),
    ]
    .prop_map(|d| Date::from_julian_day(d).expect("julian day in range"))
}

fn f() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => 0.0f64..4000.0,
        1 => any::<f64>(),
        1 => Just(f64::NAN),
        1 => Just(f64::NEG_INFINITY),
    ]
}

fn settings() -> impl Strategy<Value = GoalSettings> {
    (
        prop_oneof![3 => "[a-zA-Z ]{0,50}", 1 => ".{0,20}", 1 => "x{3990,4010}"],
        prop_oneof![3 => -2i64..13, 1 => any::<i64>()],
        f(),
        f(),
        date(),
        proptest::option::of(date()),
        prop_oneof![3 => -2i64..103, 1 => any::<i64>()],
    )
        .prop_map(
            |(
                advice_text,
                sessions_per_day,
                session_length_s,
                break_time_s,
                start,
                end,
                priority,
            )| {
                GoalSettings {
                    advice_text,
                    sessions_per_day,
                    session_length_s,
                    break_time_s,
                    start_date: start,
                    end_date: end,
                    priority,
                    steering: Default::default(),
                }
            },
        )
}

const FIELDS: &[&str] = &[
    "advice_text",
    "sessions_per_day",
    "session_length_s",
    "break_time_s",
    "start_date",
    "end_date",
    "priority",
];

#[test]
fn goal_settings_parse_never_panics_and_accepts_only_settings_in_range() {
    let (tried, rejected) = (Cell::new(0u64), Cell::new(0u64));
    super::runner()
        .run(&settings(), |s| {
            tried.set(tried.get() + 1);
            match GoalSettings::parse(s.clone()) {
                Ok(ok) => {
                    prop_assert_eq!(&ok, &s);
                    prop_assert!(!s.advice_text.trim().is_empty() && s.advice_text.len() <= 4000);
                    prop_assert!((1..=10).contains(&s.sessions_per_day));
                    prop_assert!((60.0..=3600.0).contains(&s.session_length_s));
                    prop_assert!(s.break_time_s >= 0.0 && s.break_time_s < s.session_length_s);
                    prop_assert!(s.end_date.is_none_or(|e| e >= s.start_date));
                    let years = 2000..=2100;
                    prop_assert!(years.contains(&s.start_date.year()));
                    prop_assert!(s.end_date.is_none_or(|e| years.contains(&e.year())));
                    prop_assert!((0..=100).contains(&s.priority));
                }
                Err((field, message)) => {
                    rejected.set(rejected.get() + 1);
                    prop_assert!(FIELDS.contains(&field), "unknown field {}", field);
                    prop_assert!(!message.is_empty());
                }
            }
            Ok(())
        })
        .unwrap();
    super::report("GoalSettings::parse", tried.get(), rejected.get());
}
