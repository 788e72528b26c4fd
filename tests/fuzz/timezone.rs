//! Time zones: the patient form's check (`server::domain::text::timezone`) and the calendar it
//! drives. Every name the check accepts is one the plan and the adherence report can compute a
//! local day with (the zone is found, the day's end is after the moment, the plan computed for
//! the moment holds only while the date is today), and no input panics.
use std::cell::Cell;

use proptest::prelude::*;
use server::domain::text::timezone;
use server::plan::{date_holds, local_date, local_day, local_day_end};
use time::OffsetDateTime;

/// Real zone names, near misses and arbitrary text.
fn name() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => prop::sample::select(vec![
            "UTC", "Europe/Amsterdam", "America/New_York", "Asia/Kathmandu", "Pacific/Chatham",
            "Australia/Lord_Howe", "America/St_Johns", "Etc/GMT+12", "Pacific/Kiritimati",
        ])
        .prop_map(String::from),
        2 => prop::sample::select(vec![
            "Amsterdam", "Mars/Olympus_Mons", "europe/amsterdam", "Europe/Amsterdam ", "", "/",
            "../../etc/passwd", "Europe//Amsterdam", "UTC\u{0}",
        ])
        .prop_map(String::from),
        2 => ".{0,40}",
    ]
}

/// A moment between 2000 and 2100.
fn moment() -> impl Strategy<Value = OffsetDateTime> {
    (946_684_800i64..4_102_444_800).prop_map(|s| OffsetDateTime::from_unix_timestamp(s).unwrap())
}

#[test]
fn every_accepted_time_zone_gives_a_calendar_day() {
    let (tried, rejected) = (Cell::new(0u64), Cell::new(0u64));
    super::runner()
        .run(&(name(), moment()), |(tz, t)| {
            tried.set(tried.get() + 1);
            match timezone(&tz) {
                Ok(()) => {
                    let (today, start) = local_day(&tz, t).expect("local day");
                    prop_assert!(start <= t, "{tz}: the day starts before {t}");
                    prop_assert_eq!(local_date(&tz, t).expect("local date"), today);
                    let end = local_day_end(&tz, today).expect("day end");
                    prop_assert!(t < end, "{}: the day ends after {}", tz, t);
                    prop_assert!(end - start <= time::Duration::hours(26));
                    // What a plan computed now holds for: it contains now, and the date stays
                    // today up to its last second (a cached plan is never another day's).
                    let holds = date_holds(&tz, t).expect("stretch");
                    prop_assert!(
                        holds.contains(&t),
                        "{}: the plan's stretch misses {}",
                        tz,
                        t
                    );
                    for edge in [holds.start, holds.end - time::Duration::seconds(1)] {
                        prop_assert_eq!(local_date(&tz, edge).expect("local date"), today);
                    }
                }
                Err(message) => {
                    rejected.set(rejected.get() + 1);
                    prop_assert!(!message.is_empty());
                }
            }
            Ok(())
        })
        .unwrap();
    super::report("time zones", tried.get(), rejected.get());
}
