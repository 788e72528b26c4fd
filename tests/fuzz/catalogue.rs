//! Catalogue changes (issue 13, finding 1): sequences of option additions (any group, variant
//! and id an admin might type) and retirements, applied as the server applies them
//! (`server::service::catalogue::parse_option`, `check_retire`). The property: a
//! refused addition is a 422 naming `id`, `group`, `variant`, `title`, `instructions` or
//! `media_url`; after any sequence of accepted changes the engine builds the catalogue and a
//! plan's ranking answers with exactly the offered options, for a state holding any option,
//! retired ones too, and the offered options are a catalogue the robots can read.
use std::cell::Cell;

use orirl::catalogue::Catalogue;
use proptest::prelude::*;
use protocol::{CatalogueEntry, SessionState, StateActivity};
use server::service::catalogue::{CreateOption, check_retire, engine_catalogue, parse_option};

const GROUPS: &[&str] = &[
    "neck",
    "pecs",
    "traps",
    "wrists",
    "back",
    "hips",
    "hamstrings",
    "toes",
    "elbows",
    "shoulders",
    "Back",
    "",
];
const VARIANTS: &[&str] = &["standing", "non_standing", "sitting", ""];

#[derive(Debug, Clone)]
enum Change {
    Add(CreateOption),
    Retire(usize),
}

fn create_option() -> impl Strategy<Value = CreateOption> {
    let word = |xs: &'static [&'static str]| proptest::sample::select(xs).prop_map(str::to_string);
    (
        word(GROUPS),
        word(VARIANTS),
        word(GROUPS),
        word(VARIANTS),
        prop_oneof![
            Just(None),
            "[a-z0-9_]{0,42}".prop_map(Some),
            ".{0,8}".prop_map(Some)
        ],
        prop_oneof![4 => Just("Wall slide".to_string()), 1 => ".{0,3}"],
        prop_oneof![4 => Just("Slide down a wall.".to_string()), 1 => " {0,2}"],
        proptest::option::of(prop_oneof![
            Just("https://example.org/v.mp4".to_string()),
            Just("/static/v.mp4".to_string()),
            Just("ftp://x".to_string()),
        ]),
    )
        .prop_map(|(g, v, id_g, id_v, name, title, instructions, media_url)| {
            // Mostly an id that agrees with the fields, sometimes one that does not.
            let (ig, iv) = if name.as_deref().is_some_and(|n| n.len() % 5 == 0) {
                (id_g, id_v)
            } else {
                (g.clone(), v.clone())
            };
            let id = match name {
                Some(n) => format!("{ig}.{iv}.{n}"),
                None => format!("{ig}.{iv}"),
            };
            CreateOption {
                id,
                group: g,
                variant: v,
                title,
                instructions,
                media_url,
            }
        })
}

fn change() -> impl Strategy<Value = Change> {
    prop_oneof![
        3 => create_option().prop_map(Change::Add),
        2 => any::<usize>().prop_map(Change::Retire),
    ]
}

const FIELDS: &[&str] = &[
    "id",
    "group",
    "variant",
    "title",
    "instructions",
    "media_url",
];

#[test]
fn no_sequence_of_catalogue_changes_breaks_the_engine_or_the_plan() {
    let builtin = protocol::engine::catalogue_entries(&Catalogue::prehab_rsi());
    let (tried, rejected) = (Cell::new(0u64), Cell::new(0u64));
    super::runner()
        .run(
            &(proptest::collection::vec(change(), 1..12), any::<usize>()),
            |(changes, pick)| {
                let mut all: Vec<(CatalogueEntry, bool)> =
                    builtin.iter().cloned().map(|e| (e, false)).collect();
                for c in changes {
                    tried.set(tried.get() + 1);
                    match c {
                        Change::Add(req) => match parse_option(req) {
                            Ok(e) => {
                                if !all.iter().any(|(o, _)| o.id == e.id) {
                                    all.push((e, false));
                                }
                            }
                            Err(e) => {
                                rejected.set(rejected.get() + 1);
                                prop_assert_eq!(e.status_code().as_u16(), 422);
                                let field = e.body().field.unwrap_or_default();
                                prop_assert!(FIELDS.contains(&field.as_str()), "{}", field);
                            }
                        },
                        Change::Retire(i) => {
                            let i = i % all.len();
                            let offered: Vec<CatalogueEntry> = all
                                .iter()
                                .filter(|(_, r)| !r)
                                .map(|(e, _)| e.clone())
                                .collect();
                            match check_retire(&offered, &all[i].0.id) {
                                Ok(()) => all[i].1 = true,
                                Err(e) => {
                                    rejected.set(rejected.get() + 1);
                                    prop_assert_eq!(e.status_code().as_u16(), 409);
                                }
                            }
                        }
                    }
                }
                let entries: Vec<CatalogueEntry> = all.iter().map(|(e, _)| e.clone()).collect();
                let offered: Vec<CatalogueEntry> = all
                    .iter()
                    .filter(|(_, r)| !r)
                    .map(|(e, _)| e.clone())
                    .collect();
                let catalogue = engine_catalogue(&entries);
                prop_assert!(catalogue.is_ok(), "{:?}", catalogue.err());
                prop_assert!(catalogue.unwrap().is_product());
                // What robots get is a catalogue they can read.
                prop_assert!(protocol::engine::catalogue(&offered).is_ok());
                let done = &entries[pick % entries.len()];
                let state = SessionState {
                    activities: vec![StateActivity {
                        option: done.id.clone(),
                        duration_s: 60.0,
                    }],
                };
                let goal = protocol::PlanGoal {
                    goal_id: uuid::Uuid::nil(),
                    goal_version: 1,
                    advice_set: "pelvic_tilt".into(),
                    target_groups: vec!["back".into()],
                    advice_text: String::new(),
                    session_length_s: 600.0,
                    break_time_s: 300.0,
                    sessions_per_day: 1,
                    sessions_done_today: 0,
                    steering: protocol::Steering::AdvisedFirst,
                };
                let ranked = server::plan::rank::rank(&entries, &offered, &goal, None, &state);
                prop_assert!(ranked.is_ok(), "{:?}", ranked.err());
                let ranked = ranked.unwrap();
                prop_assert_eq!(ranked.len(), offered.len());
                for r in &ranked {
                    prop_assert!(offered.iter().any(|o| o.id == r.option));
                }
                Ok(())
            },
        )
        .unwrap();
    super::report(
        "catalogue changes (additions, retirements)",
        tried.get(),
        rejected.get(),
    );
}
