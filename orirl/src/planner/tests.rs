//! Tests of the planner against brute force, the plain recursion and the full tables.
use super::*;
use crate::features::add_phi;

/// Brute force: enumerate every action sequence (representative seconds).
fn brute(cat: &Catalogue, length: f64, w: &[f64], s: &Counts) -> f64 {
    if s.elapsed_s >= length {
        return 0.0;
    }
    let mut best = 0.0f64;
    for o in cat.options() {
        for b in DurationBucket::ALL {
            let mut phi = [0.0; N_FEATURES];
            add_phi(
                s,
                o.group,
                o.variant,
                b,
                b.representative_seconds(),
                1.0,
                &mut phi,
            );
            let n = s.after(o.group, o.variant, b.representative_seconds());
            best = best.max(dot(w, &phi) + GAMMA * brute(cat, length, w, &n));
        }
    }
    best
}

fn tiny_catalogue() -> Catalogue {
    use crate::catalogue::OptionSpec;
    Catalogue::new(vec![
        OptionSpec::new("neck.standing", Group::Neck, Variant::Standing),
        OptionSpec::new("neck.non_standing", Group::Neck, Variant::NonStanding),
        OptionSpec::new("back.standing", Group::Back, Variant::Standing),
        OptionSpec::new("back.non_standing", Group::Back, Variant::NonStanding),
    ])
    .unwrap()
}

#[test]
fn value_matches_brute_force_on_a_fixed_reward() {
    let cat = tiny_catalogue();
    let mut w = vec![0.0; N_FEATURES];
    w[ACT_GROUP + 4] = 1.0;
    w[X2 + 4] = -0.3;
    w[ACT_STANDING] = 0.4;
    w[T + 3] = -2.0;
    w[ACT_DUR] = -0.2;
    let mut p = Planner::new(&cat, 240.0, &w, PlannerOptions::default()).unwrap();
    let s = Counts::default();
    let v = p.value(&s);
    assert!((v - brute(&cat, 240.0, &w, &s)).abs() < 1e-9);
    let mu = p.optimal_feature_sum(&s);
    assert!(
        (dot(&w, &mu) - v).abs() < 1e-9,
        "the planned trajectory achieves V*"
    );
}

/// The table kernel against the plain recursion over `step_reward`, value for value
/// (exactly equal, not within a tolerance), for all and for some of the arms.
#[test]
fn lattice_table_equals_the_plain_recursion_exactly() {
    fn naive(
        part: &CountReward,
        x: [u16; 8],
        m: usize,
        memo: &mut KeyMap<(u128, usize), f64>,
    ) -> f64 {
        if let Some(&v) = memo.get(&(pack(&x), m)) {
            return v;
        }
        let r: Vec<f64> = part.pick.iter().map(|&d| part.step_reward(&x, d)).collect();
        let v = if m == 1 {
            r.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        } else {
            let mut o = f64::NEG_INFINITY;
            for (j, &d) in part.pick.iter().enumerate() {
                let mut n = x;
                n[d] += 1;
                let v = r[j] + GAMMA * naive(part, n, m - 1, memo);
                if j == 0 || v > o {
                    o = v;
                }
            }
            o
        };
        memo.insert((pack(&x), m), v);
        v
    }
    let arms: Vec<Arm> = (0..8)
        .map(|i| {
            let f = i as f64;
            Arm {
                act: 0.37 * f - 1.1,
                a: 0.13 * (f * 1.7).sin(),
                b: -0.05 * f + 0.11,
                c: 0.07 * (f * 0.9).cos(),
            }
        })
        .collect();
    for (pick, root) in [
        ((0..8).collect::<Vec<_>>(), [0u16; 8]),
        (vec![1, 3, 6], [0, 2, 0, 1, 0, 0, 3, 0]),
        (vec![0, 1], [1, 0, 0, 0, 0, 0, 0, 0]),
    ] {
        let part = CountReward::new(arms.clone(), pick.clone());
        let h = if pick.len() == 8 { 6 } else { 9 };
        let t = part.build_table(&root, h);
        let mut memo = KeyMap::default();
        for p in 0..t.lat.delta.len() {
            let layer = t.lat.layer_of(p);
            let mut x = root;
            for (j, &d) in pick.iter().enumerate() {
                x[d] += t.lat.delta[p][j];
            }
            for m in 1..=h - layer {
                let want = naive(&part, x, m, &mut memo);
                assert_eq!(t.w[t.lat.value_index(p, m)], want, "{x:?} m={m}");
            }
        }
    }
}

/// A small deterministic generator for the randomised checks.
struct Lcg(u64);
impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

fn random_arms(rng: &mut Lcg) -> Vec<Arm> {
    (0..8)
        .map(|_| Arm {
            act: rng.range(-1.5, 1.5),
            a: rng.range(-0.4, 0.4),
            b: rng.range(-0.3, 0.15),
            c: rng.range(-0.3, 0.15),
        })
        .collect()
}

/// Without count terms the per-m values equal every point's table values exactly.
#[test]
fn flat_values_equal_the_table_exactly() {
    let mut rng = Lcg(3);
    for pick in [(0..8).collect::<Vec<_>>(), vec![1, 4]] {
        let arms: Vec<Arm> = (0..8)
            .map(|i| Arm {
                act: if i % 3 == 0 {
                    1.0
                } else {
                    rng.range(-1.0, 1.0)
                },
                ..Arm::default()
            })
            .collect();
        let part = CountReward::new(arms, pick.clone());
        let flat = part.flat_values(7);
        let mut root = [0u16; 8];
        root[pick[1]] = 2;
        let t = part.build_table(&root, 7);
        for p in 0..t.lat.delta.len() {
            let layer = t.lat.layer_of(p);
            for m in 1..=7 - layer {
                assert_eq!(t.w[t.lat.value_index(p, m)], flat[m]);
            }
        }
        let flat_part = CountPart::new(
            CountReward::new(part.arms.clone(), pick),
            PlannerOptions::default(),
        )
        .with_flat(7);
        assert!(flat_part.flat.is_some());
    }
}

/// The tail bounds are never below the exact value, whatever the anchor depth.
#[test]
fn tail_bound_is_an_upper_bound() {
    let mut rng = Lcg(7);
    for case in 0..12 {
        let pick: Vec<usize> = if case % 3 == 2 {
            vec![0, 2, 5]
        } else {
            (0..8).collect()
        };
        let part = CountReward::new(random_arms(&mut rng), pick);
        let mut root = [0u16; 8];
        if case % 2 == 1 {
            root[part.pick[0]] = 2;
            root[part.pick[1]] = 1;
        }
        let h = if part.pick.len() == 8 { 6 } else { 10 };
        let t = part.build_table(&root, h);
        let mut ub = vec![0.0; h + 1];
        for p in 0..t.lat.delta.len() {
            let layer = t.lat.layer_of(p);
            let left = h - layer;
            let mut x = root;
            for (j, &d) in part.pick.iter().enumerate() {
                x[d] += t.lat.delta[p][j];
            }
            let g = |m: usize| {
                if m == 0 {
                    0.0
                } else {
                    t.w[t.lat.value_index(p, m)]
                }
            };
            for from in 0..left {
                part.tail_bound(&x, from, g(from), left, &mut ub);
                for m in from + 1..=left {
                    assert!(ub[m] >= g(m), "case {case} {x:?} from {from} m {m}");
                }
                ub.iter_mut().for_each(|v| *v = f64::INFINITY);
                part.refined_bound(&x, from, g(from), left, &mut ub);
                for m in from + 1..=left {
                    assert!(
                        ub[m] >= g(m),
                        "refined: case {case} {x:?} from {from} m {m}"
                    );
                }
                ub.iter_mut().for_each(|v| *v = f64::INFINITY);
                part.subset_bound(&x, !0u64 << (from + 1), left, &mut ub);
                for m in from + 1..=left {
                    assert!(ub[m] >= g(m), "subset: case {case} {x:?} from {from} m {m}");
                }
            }
        }
    }
}

/// Rewards that planning meets along a fit: the presets' (with one group liked more), random
/// ones with count terms of realistic size, and θ = 0.
fn session_rewards(rng: &mut Lcg) -> Vec<Vec<f64>> {
    use crate::simulator::Traits;
    let mut rewards: Vec<Vec<f64>> = Vec::new();
    for name in ["back_lover", "variety_seeker", "neck_fan", "average"] {
        let mut w = Traits::preset(name).unwrap().theta().to_vec();
        w[ACT_GROUP + 3] += 1.0;
        rewards.push(w);
    }
    for _ in 0..6 {
        let mut w = vec![0.0; N_FEATURES];
        for (f, v) in w.iter_mut().enumerate() {
            *v = match f {
                _ if (X2..XX + 8).contains(&f) => rng.range(-0.25, 0.1),
                _ if (X..X + 8).contains(&f) => rng.range(-0.3, 0.3),
                _ => rng.range(-1.5, 1.5),
            };
        }
        rewards.push(w);
    }
    rewards.push(vec![0.0; N_FEATURES]);
    rewards
}

/// ψ the old way: φ(s′) plus γ times `planned_feature_sum` of the whole optimal continuation
/// of each kind (the planner's own paths), which `action_features` now adds up part by part.
fn whole_continuation_psi(p: &mut Planner, s: &Counts) -> Vec<[f64; N_FEATURES]> {
    let succ = p.successors(s);
    let mut out = Vec::new();
    for g in (0..8).filter(|&g| p.group_ok[g]) {
        for v in (0..2).filter(|&v| p.variant_ok[v]) {
            for b in DurationBucket::ALL {
                let (m, _) = succ.best_future(g, v, b.index());
                let (group, variant) = (Group::ALL[g], Variant::ALL[v]);
                let secs = b.representative_seconds();
                let next = s.after(group, variant, secs);
                let mut psi = [0.0; N_FEATURES];
                add_phi(s, group, variant, b, secs, 1.0, &mut psi);
                if m > 0 {
                    let gp = p.groups.path(&next.x, m);
                    let vp = p.variants.path(&Planner::v8(&next.v), m);
                    let dp = p.durations.path(next.elapsed_s, m);
                    let steps: Vec<_> = (0..m)
                        .map(|i| (Group::ALL[gp[i]], Variant::ALL[vp[i]], dp[i]))
                        .collect();
                    let cont = crate::trajectory::planned_feature_sum(&steps, &next);
                    for f in 0..N_FEATURES {
                        psi[f] += GAMMA * cont[f];
                    }
                }
                out.push(psi);
            }
        }
    }
    out
}

/// ψ summed part by part (groups, variants, durations) is bit for bit ψ of the whole
/// continuation, along random sessions under random and realistic rewards.
#[test]
fn psi_by_parts_equals_the_whole_continuations_feature_sum_exactly() {
    let cat = Catalogue::prehab_rsi();
    let mut rng = Lcg(5);
    let mut continued = 0;
    for (i, w) in session_rewards(&mut rng).iter().enumerate() {
        let mut p = Planner::new(&cat, 600.0, w, PlannerOptions::default()).unwrap();
        let mut s = Counts::default();
        while s.elapsed_s < 600.0 {
            let by_parts: Vec<_> = p.action_features(&s).iter().map(|a| a.psi).collect();
            let whole = whole_continuation_psi(&mut p, &s);
            assert_eq!(by_parts, whole, "reward {i} {s:?}");
            continued += by_parts
                .iter()
                .zip(p.action_features(&s))
                .filter(|(psi, a)| {
                    let mut phi = [0.0; N_FEATURES];
                    add_phi(
                        &s,
                        a.group,
                        a.variant,
                        a.bucket,
                        a.bucket.representative_seconds(),
                        1.0,
                        &mut phi,
                    );
                    **psi != phi
                })
                .count();
            let g = Group::ALL[(rng.unit() * 8.0) as usize % 8];
            let v = Variant::ALL[(rng.unit() * 2.0) as usize % 2];
            s = s.after(g, v, rng.range(20.0, 200.0).round());
        }
    }
    // Most kinds continue after their activity: the sums were compared, not only φ.
    assert!(continued > 1000, "{continued} kinds with a continuation");
}

/// Planning the group part only as deep as needed gives exactly (bit for bit) the values,
/// Q*, ψ and optimal continuations of the full-depth tables, along random sessions under
/// random and realistic rewards.
#[test]
fn bounded_planning_equals_full_tables_exactly() {
    let cat = Catalogue::prehab_rsi();
    let mut rng = Lcg(11);
    for (i, w) in session_rewards(&mut rng).iter().enumerate() {
        let length = if i % 4 == 3 { 300.0 } else { 600.0 };
        let mut full = Planner::new(&cat, length, w, PlannerOptions::default()).unwrap();
        full.bounded = false;
        let mut fast = Planner::new(&cat, length, w, PlannerOptions::default()).unwrap();
        let mut s = Counts::default();
        loop {
            assert_eq!(fast.value(&s), full.value(&s), "reward {i} {s:?}");
            assert_eq!(fast.q_table(&s), full.q_table(&s), "reward {i} {s:?}");
            assert_eq!(fast.optimal_steps(&s), full.optimal_steps(&s), "reward {i}");
            assert_eq!(
                fast.action_features(&s),
                full.action_features(&s),
                "reward {i}"
            );
            if s.elapsed_s >= length {
                break;
            }
            let g = Group::ALL[(rng.unit() * 8.0) as usize % 8];
            let v = Variant::ALL[(rng.unit() * 2.0) as usize % 2];
            s = s.after(g, v, rng.range(20.0, 200.0).round());
        }
    }
}

#[test]
fn activities_left_counts_starts_before_the_end() {
    assert_eq!(activities_left(0.0, 600.0), 14);
    assert_eq!(activities_left(15.0, 60.0), 1);
    assert_eq!(activities_left(60.0, 60.0), 0);
}
