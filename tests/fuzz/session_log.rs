//! The session-log path: JSON bytes → `server::extract::parse_json::<SessionLog>` (what the
//! `ApiJson` extractor runs) → `server::api::robot::validate_log`.
use std::cell::Cell;
use std::collections::HashSet;

use orirl::trajectory::{MAX_ACTIVITIES, MAX_ACTIVITY_S};
use proptest::prelude::*;
use protocol::{ActivityRecord, EndReason, EventKind, SessionEvent, SessionLog};
use serde_json::{Value, json};
use server::ApiError;
use server::api::robot::validate_log;
use server::service::sessions::check_clock;
use time::OffsetDateTime;

const OPTIONS: &[&str] = &[
    "back.standing",
    "back.non_standing",
    "neck.standing",
    "wrist.non_standing",
];

fn options() -> HashSet<String> {
    OPTIONS.iter().map(|s| s.to_string()).collect()
}

/// The server's clock in these runs (2026-05-28); times past it by more than an hour are
/// refused.
const NOW: i64 = 1_780_000_000;
/// 2000-01-01T00:00:00Z: times before it are refused.
const Y2K: i64 = 946_684_800;

/// A time anywhere the type allows, around the year bounds (year 0, 2000-01-01, the server's
/// clock plus an hour), or (mostly) within a day of the server's clock so that some logs are
/// valid.
fn instant() -> impl Strategy<Value = OffsetDateTime> {
    prop_oneof![
        6 => (-200_000i64..200_000).prop_map(|d| NOW + d),
        1 => -377_705_116_800i64..=253_402_300_799,
        1 => (-4_000i64..4_000).prop_map(|d| Y2K + d),
        1 => (-4_000i64..4_000).prop_map(|d| NOW + 3_600 + d),
        1 => (-4_000i64..4_000).prop_map(|d| -62_167_219_200 + d),
    ]
    .prop_map(|s| OffsetDateTime::from_unix_timestamp(s).expect("in range"))
}

fn seconds() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => 0.0f64..2000.0,
        1 => any::<f64>(),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => -100.0f64..0.0,
        1 => 80_000.0f64..1e300,
    ]
}

fn option_id() -> impl Strategy<Value = String> {
    prop_oneof![
        6 => proptest::sample::select(OPTIONS).prop_map(str::to_string),
        1 => ".{0,40}",
    ]
}

fn end_reason() -> impl Strategy<Value = EndReason> {
    prop_oneof![
        Just(EndReason::TimeBudget),
        Just(EndReason::PatientStopped),
        Just(EndReason::Aborted)
    ]
}

fn event_kind() -> impl Strategy<Value = EventKind> {
    prop_oneof![
        Just(EventKind::BreakPrompt),
        Just(EventKind::Greet),
        Just(EventKind::AdvicePresented),
        Just(EventKind::Farewell)
    ]
}

fn log() -> impl Strategy<Value = SessionLog> {
    (
        (any::<u128>(), any::<u128>(), -3i64..1000, -3i64..1000),
        instant(),
        prop_oneof![3 => 0i64..7200, 1 => any::<i32>().prop_map(i64::from)],
        end_reason(),
        // Activity counts: a few, or around the engine's limit (`MAX_ACTIVITIES`).
        prop_oneof![
            4 => proptest::collection::vec((option_id(), -100i64..8000, seconds()), 0..12),
            1 => proptest::collection::vec(
                (option_id(), -100i64..8000, seconds()),
                (MAX_ACTIVITIES - 2)..(MAX_ACTIVITIES + 3)
            ),
        ],
        proptest::collection::vec((event_kind(), -100i64..8000), 0..6),
    )
        .prop_map(|((sid, gid, gv, pv), start, len, end_reason, acts, evs)| {
            let ended_at = start
                .checked_add(time::Duration::seconds(len))
                .unwrap_or(start);
            let at = |off: i64| {
                start
                    .checked_add(time::Duration::seconds(off))
                    .unwrap_or(start)
            };
            SessionLog {
                session_id: uuid::Uuid::from_u128(sid),
                goal_id: uuid::Uuid::from_u128(gid),
                goal_version: gv,
                plan_version: pv,
                started_at: start,
                ended_at,
                end_reason,
                activities: acts
                    .into_iter()
                    .map(|(option, off, duration_s)| ActivityRecord {
                        option,
                        started_at: at(off),
                        duration_s,
                    })
                    .collect(),
                events: evs
                    .into_iter()
                    .map(|(kind, off)| SessionEvent { kind, at: at(off) })
                    .collect(),
            }
        })
}

/// A clean refusal of a parsed log: 422 naming a field the log has.
fn assert_clean_validation(e: &ApiError) {
    assert_eq!(e.status_code().as_u16(), 422, "{e:?}");
    let field = e.body().field.expect("a validation error names its field");
    let known = [
        "goal_version",
        "plan_version",
        "started_at",
        "ended_at",
        "activities",
        "events[",
    ];
    assert!(
        known.iter().any(|k| field.starts_with(k)),
        "unexpected field {field}"
    );
}

#[test]
fn validate_log_never_panics_and_accepts_only_sound_logs() {
    let opts = options();
    let (tried, rejected) = (Cell::new(0u64), Cell::new(0u64));
    super::runner()
        .run(&log(), |log| {
            tried.set(tried.get() + 1);
            let now = OffsetDateTime::from_unix_timestamp(NOW).unwrap();
            let checked =
                validate_log(&log, &opts, "prehab-rsi").and_then(|()| check_clock(&log, now));
            match checked {
                Ok(()) => {
                    // The oracle: what the validator accepted is sound.
                    let (earliest, latest) = (
                        OffsetDateTime::from_unix_timestamp(Y2K).unwrap(),
                        now + time::Duration::hours(1),
                    );
                    let times = [log.started_at, log.ended_at]
                        .into_iter()
                        .chain(log.activities.iter().map(|a| a.started_at))
                        .chain(log.events.iter().map(|e| e.at));
                    for t in times {
                        prop_assert!((earliest..=latest).contains(&t), "{}", t);
                        prop_assert_eq!(server::db::timestamp(t).len(), 30);
                    }
                    let window = (log.ended_at - log.started_at).as_seconds_f64();
                    prop_assert!((0.0..=86_400.0).contains(&window));
                    prop_assert!(log.goal_version >= 1 && log.plan_version >= 0);
                    prop_assert!(log.activities.len() <= MAX_ACTIVITIES);
                    for a in &log.activities {
                        prop_assert!(opts.contains(&a.option));
                        prop_assert!(a.duration_s <= MAX_ACTIVITY_S);
                        prop_assert!(a.duration_s.is_finite() && a.duration_s >= 0.0);
                        prop_assert!(a.duration_s <= window + 2.0);
                    }
                }
                Err(e) => {
                    rejected.set(rejected.get() + 1);
                    assert_clean_validation(&e);
                }
            }
            Ok(())
        })
        .unwrap();
    super::report(
        "validate_log (structured logs)",
        tried.get(),
        rejected.get(),
    );
}

/// A valid log as JSON, to be mutated.
fn valid_json() -> Value {
    json!({
        "session_id": "6f1c1d7e-4a8e-4c1e-9d3e-3b8c0d9e0a11",
        "goal_id": "0d6f1b2a-3c4d-4e5f-8a9b-0c1d2e3f4a5b",
        "goal_version": 1,
        "plan_version": 0,
        "started_at": "2026-03-01T10:00:00Z",
        "ended_at": "2026-03-01T10:10:00Z",
        "end_reason": "time_budget",
        "activities": [
            { "option": "back.standing", "started_at": "2026-03-01T10:00:30Z", "duration_s": 95.0 },
            { "option": "neck.standing", "started_at": "2026-03-01T10:02:30Z", "duration_s": 150.0 }
        ],
        "events": [ { "kind": "break_prompt", "at": "2026-03-01T10:05:05Z" } ]
    })
}

fn json_leaf() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(Value::from),
        any::<f64>()
            .prop_map(|f| serde_json::Number::from_f64(f).map_or(Value::Null, Value::Number)),
        ".{0,30}".prop_map(Value::String),
        Just(json!("2026-03-01T10:05:00Z")),
        Just(json!("9999-12-31T23:59:60Z")),
        Just(json!("-0001-01-01T00:00:00Z")),
        Just(json!([])),
        Just(json!({})),
    ]
}

/// One edit of a node, chosen by its pre-order index modulo the document's node count.
#[derive(Debug, Clone)]
enum Edit {
    Replace(usize, Value),
    Remove(usize),
    AddKey(usize, String, Value),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), json_leaf()).prop_map(|(i, v)| Edit::Replace(i, v)),
        any::<usize>().prop_map(Edit::Remove),
        (any::<usize>(), "[a-z_]{1,12}", json_leaf()).prop_map(|(i, k, v)| Edit::AddKey(i, k, v)),
    ]
}

fn count_nodes(v: &Value) -> usize {
    1 + match v {
        Value::Array(a) => a.iter().map(count_nodes).sum(),
        Value::Object(o) => o.values().map(count_nodes).sum(),
        _ => 0,
    }
}

fn apply(doc: &mut Value, edit: &Edit) {
    let total = count_nodes(doc);
    match edit {
        Edit::Replace(i, new) => replace_nth(doc, i % total, new.clone()),
        Edit::Remove(i) => remove_nth(doc, i % total),
        Edit::AddKey(i, k, new) => {
            let idx = i % total;
            with_nth(doc, idx, &mut |node| {
                if let Value::Object(o) = node {
                    o.insert(k.clone(), new.clone());
                }
            });
        }
    }
}

fn with_nth(v: &mut Value, idx: usize, f: &mut dyn FnMut(&mut Value)) {
    fn go(v: &mut Value, n: &mut usize, f: &mut dyn FnMut(&mut Value)) -> bool {
        if *n == 0 {
            f(v);
            return true;
        }
        *n -= 1;
        match v {
            Value::Array(a) => a.iter_mut().any(|c| go(c, n, f)),
            Value::Object(o) => o.values_mut().any(|c| go(c, n, f)),
            _ => false,
        }
    }
    let mut n = idx;
    go(v, &mut n, f);
}

fn replace_nth(doc: &mut Value, idx: usize, new: Value) {
    with_nth(doc, idx, &mut |node| *node = new.clone());
}

fn remove_nth(doc: &mut Value, idx: usize) {
    // Removing node idx = removing it from its parent; mark it, then drop marked children.
    const MARK: &str = "\u{0}remove-me\u{0}";
    replace_nth(doc, idx, Value::String(MARK.into()));
    fn sweep(v: &mut Value) {
        match v {
            Value::Array(a) => {
                a.retain(|c| c != MARK);
                a.iter_mut().for_each(sweep);
            }
            Value::Object(o) => {
                o.retain(|_, c| c != MARK);
                o.values_mut().for_each(sweep);
            }
            _ => {}
        }
    }
    sweep(doc);
}

/// Parse then validate, as the upload handler does; a refusal must be a 4xx.
fn upload_path(bytes: &[u8], opts: &HashSet<String>) -> Result<(), ApiError> {
    let log: SessionLog = server::extract::parse_json(bytes)?;
    validate_log(&log, opts, "prehab-rsi")
}

fn check_refusal(e: &ApiError) {
    let status = e.status_code().as_u16();
    assert!(status == 400 || status == 422, "{status} {e:?}");
    let body = e.body();
    assert!(!body.message.is_empty());
    if status == 422 {
        assert!(body.field.is_some(), "a 422 names its field: {body:?}");
    }
}

#[test]
fn mutated_session_log_json_is_parsed_or_refused_cleanly() {
    let opts = options();
    let (tried, rejected) = (Cell::new(0u64), Cell::new(0u64));
    let strategy = proptest::collection::vec(edit(), 1..6);
    super::runner()
        .run(&strategy, |edits| {
            let mut doc = valid_json();
            for e in &edits {
                apply(&mut doc, e);
            }
            let bytes = serde_json::to_vec(&doc).unwrap();
            tried.set(tried.get() + 1);
            if let Err(e) = upload_path(&bytes, &opts) {
                rejected.set(rejected.get() + 1);
                check_refusal(&e);
            }
            Ok(())
        })
        .unwrap();
    super::report(
        "session-log JSON (mutated documents)",
        tried.get(),
        rejected.get(),
    );
}

#[test]
fn arbitrary_bytes_and_truncations_are_refused_cleanly() {
    let opts = options();
    let valid = serde_json::to_vec(&valid_json()).unwrap();
    let (tried, rejected) = (Cell::new(0u64), Cell::new(0u64));
    let strategy = prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..300),
        (0..valid.len()).prop_map(move |n| valid[..n].to_vec()),
        "[\\[\\]{}\",:0-9a-z. ]{0,200}".prop_map(String::into_bytes),
    ];
    super::runner()
        .run(&strategy, |bytes| {
            tried.set(tried.get() + 1);
            if let Err(e) = upload_path(&bytes, &opts) {
                rejected.set(rejected.get() + 1);
                check_refusal(&e);
            }
            Ok(())
        })
        .unwrap();
    super::report(
        "session-log bytes (arbitrary / truncated)",
        tried.get(),
        rejected.get(),
    );
}

#[test]
fn deeply_nested_json_is_refused_not_overflowing_the_stack() {
    for depth in [100, 1_000, 100_000] {
        let bytes = format!("{}{}", "[".repeat(depth), "]".repeat(depth));
        let e = upload_path(bytes.as_bytes(), &options()).unwrap_err();
        check_refusal(&e);
        let obj = format!("{}1{}", "{\"a\":".repeat(depth), "}".repeat(depth));
        check_refusal(&upload_path(obj.as_bytes(), &options()).unwrap_err());
    }
}

#[test]
fn storing_any_time_never_panics_and_keeps_one_width() {
    let strategy = (-377_705_116_800i64..=253_402_300_799, -86_399i32..=86_399);
    let tried = Cell::new(0u64);
    super::runner()
        .run(&strategy, |(s, offset)| {
            tried.set(tried.get() + 1);
            let offset = time::UtcOffset::from_whole_seconds(offset).unwrap();
            let t = OffsetDateTime::from_unix_timestamp(s)
                .unwrap()
                .checked_to_offset(offset)
                .unwrap_or(OffsetDateTime::from_unix_timestamp(s).unwrap());
            prop_assert_eq!(server::db::timestamp(t).len(), 30);
            Ok(())
        })
        .unwrap();
    super::report("db::timestamp (any instant, any offset)", tried.get(), 0);
}
