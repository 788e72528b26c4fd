//! The planner against brute-force enumeration, and the beam search's measured gap.
mod common;

use orirl::catalogue::{Catalogue, OptionSpec};
use orirl::features::{Counts, DurationBucket, GAMMA, Group, N_FEATURES, Variant, add_phi};
use orirl::planner::{Planner, PlannerOptions, dot};
use orirl::simulator::Traits;
use orirl::task::{Task, omega};
use orirl::trajectory::planned_feature_sum;
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn tiny() -> Catalogue {
    Catalogue::new(vec![
        OptionSpec::new("neck.standing", Group::Neck, Variant::Standing),
        OptionSpec::new("neck.non_standing", Group::Neck, Variant::NonStanding),
        OptionSpec::new("wrists.standing", Group::Wrists, Variant::Standing),
        OptionSpec::new("wrists.non_standing", Group::Wrists, Variant::NonStanding),
    ])
    .unwrap()
}

/// V* by enumerating every action sequence.
fn brute(cat: &Catalogue, length: f64, w: &[f64], s: &Counts) -> f64 {
    if s.elapsed_s >= length {
        return 0.0;
    }
    let mut best = 0.0f64;
    for o in cat.options() {
        for b in DurationBucket::ALL {
            best = best.max(brute_q(cat, length, w, s, o.group, o.variant, b));
        }
    }
    best
}

fn brute_q(
    cat: &Catalogue,
    length: f64,
    w: &[f64],
    s: &Counts,
    g: Group,
    v: Variant,
    b: DurationBucket,
) -> f64 {
    let mut phi = [0.0; N_FEATURES];
    add_phi(s, g, v, b, b.representative_seconds(), 1.0, &mut phi);
    dot(w, &phi) + GAMMA * brute(cat, length, w, &s.after(g, v, b.representative_seconds()))
}

fn random_reward(rng: &mut ChaCha8Rng, scale: f64) -> Vec<f64> {
    (0..N_FEATURES)
        .map(|_| rng.random_range(-scale..scale))
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, .. ProptestConfig::default() })]

    #[test]
    fn planner_value_and_q_match_brute_force_on_tiny_instances(
        seed in 0u64..10_000,
        length in 60.0f64..190.0,
        prefix in proptest::collection::vec((0usize..4, 10.0f64..100.0), 0..2),
    ) {
        let cat = tiny();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let w = random_reward(&mut rng, 1.0);
        let mut s = Counts::default();
        for (o, secs) in prefix {
            let spec = &cat.options()[o];
            s = s.after(spec.group, spec.variant, secs);
        }
        let mut p = Planner::new(&cat, length, &w, PlannerOptions::default()).unwrap();
        let v = p.value(&s);
        prop_assert!((v - brute(&cat, length, &w, &s)).abs() < 1e-9);
        let q = p.q_table(&s);
        for o in cat.options() {
            for b in DurationBucket::ALL {
                let bq = brute_q(&cat, length, &w, &s, o.group, o.variant, b);
                prop_assert!((q.get(o.group, o.variant, b) - bq).abs() < 1e-9);
            }
        }
        // The planned trajectory achieves V*, and ψ reproduces Q*.
        let mu = planned_feature_sum(&p.optimal_steps(&s), &s);
        prop_assert!((dot(&w, &mu) - v).abs() < 1e-9);
        for a in p.action_features(&s) {
            prop_assert!((dot(&w, &a.psi) - a.q).abs() < 1e-9);
        }
    }
}

#[test]
fn exact_plan_of_a_full_600_s_session_achieves_its_value() {
    let cat = Catalogue::prehab_rsi();
    let task = &Task::prehab_tasks(600.0)[3];
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for i in 0..4 {
        let w = if i == 0 {
            omega(&Traits::preset("back_lover").unwrap().theta(), 1.0, task).to_vec()
        } else {
            random_reward(&mut rng, 0.5)
        };
        let mut p = Planner::new(&cat, 600.0, &w, PlannerOptions::default()).unwrap();
        let s = Counts::default();
        let v = p.value(&s);
        let steps = p.optimal_steps(&s);
        assert!(p.is_exact());
        assert!((dot(&w, &planned_feature_sum(&steps, &s)) - v).abs() < 1e-9);
        let q = p.q_table(&s);
        let best_q =
            q.q.iter()
                .flatten()
                .flatten()
                .fold(0.0f64, |a, &b| a.max(b));
        assert!((best_q - v).abs() < 1e-9, "V* = max(0, max Q*)");
    }
}

/// The beam search against the exact optimum at 600 s: random reward vectors (like the
/// intermediate iterates of inference) and realistic ones. Prints the gaps it measures.
#[test]
fn beam_gap_to_exact_at_600_s_is_measured_and_small() {
    let cat = Catalogue::prehab_rsi();
    let task = &Task::prehab_tasks(600.0)[0];
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let beam = PlannerOptions {
        max_exact_states: 0,
        beam_width: 256,
    };
    let mut gaps = Vec::new();
    for i in 0..12 {
        let w: Vec<f64> = if i < 4 {
            omega(
                &Traits::preset(Traits::PRESETS[i]).unwrap().theta(),
                1.0,
                task,
            )
            .to_vec()
        } else {
            random_reward(&mut rng, 0.3 + 0.2 * (i % 3) as f64)
        };
        let s = Counts::default();
        let exact = Planner::new(&cat, 600.0, &w, PlannerOptions::default())
            .unwrap()
            .value(&s);
        let mut bp = Planner::new(&cat, 600.0, &w, beam).unwrap();
        let approx = bp.value(&s);
        assert!(!bp.is_exact());
        assert!(
            approx <= exact + 1e-9,
            "the beam's value is achievable, so never above V*"
        );
        let steps = bp.optimal_steps(&s);
        assert!((dot(&w, &planned_feature_sum(&steps, &s)) - approx).abs() < 1e-9);
        gaps.push((exact - approx) / exact.abs().max(1.0));
    }
    // Narrower beams, for the record (not asserted).
    for width in [4, 16, 64] {
        let mut worst = 0.0f64;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for i in 4..12 {
            let w = random_reward(&mut rng, 0.3 + 0.2 * (i % 3) as f64);
            let s = Counts::default();
            let exact = Planner::new(&cat, 600.0, &w, PlannerOptions::default())
                .unwrap()
                .value(&s);
            let approx = Planner::new(
                &cat,
                600.0,
                &w,
                PlannerOptions {
                    max_exact_states: 0,
                    beam_width: width,
                },
            )
            .unwrap()
            .value(&s);
            worst = worst.max((exact - approx) / exact.abs().max(1.0));
        }
        println!(
            "beam width {width} vs exact at 600 s: max relative gap {worst:.2e} over 8 random rewards"
        );
    }
    let max = gaps.iter().cloned().fold(0.0, f64::max);
    let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
    println!(
        "beam width 256 vs exact at 600 s: mean relative gap {mean:.2e}, max {max:.2e} over {} rewards",
        gaps.len()
    );
    assert!(max < 0.02, "max relative gap {max}");
}

#[test]
fn hour_long_sessions_plan_with_the_beam_and_report_its_gap_to_a_wider_beam() {
    let cat = Catalogue::prehab_rsi();
    let task = &Task::prehab_tasks(3600.0)[4];
    let w = omega(
        &Traits::preset("variety_seeker").unwrap().theta(),
        1.0,
        task,
    );
    let s = Counts::default();
    let mut narrow = Planner::new(
        &cat,
        3600.0,
        &w,
        PlannerOptions {
            beam_width: 64,
            ..PlannerOptions::default()
        },
    )
    .unwrap();
    let mut wide = Planner::new(
        &cat,
        3600.0,
        &w,
        PlannerOptions {
            beam_width: 512,
            ..PlannerOptions::default()
        },
    )
    .unwrap();
    let (vn, vw) = (narrow.value(&s), wide.value(&s));
    let steps = wide.optimal_steps(&s);
    assert!(!steps.is_empty());
    assert!((dot(&w, &planned_feature_sum(&steps, &s)) - vw).abs() < 1e-6);
    println!(
        "3600 s: beam 64 value {vn:.4}, beam 512 value {vw:.4}, relative gap {:.2e}",
        (vw - vn) / vw.abs().max(1.0)
    );
    assert!(vw >= vn - 1e-6 * vw.abs().max(1.0) || (vw - vn).abs() < 1e-3);
}

#[test]
fn non_product_catalogues_are_refused_not_mis_planned() {
    let cat = Catalogue::new(vec![
        OptionSpec::new("neck.standing", Group::Neck, Variant::Standing),
        OptionSpec::new("back.non_standing", Group::Back, Variant::NonStanding),
    ])
    .unwrap();
    assert!(Planner::new(&cat, 600.0, &[0.0; N_FEATURES], PlannerOptions::default()).is_err());
}
