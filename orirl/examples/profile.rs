//! Profiling driver (not a benchmark): `cargo run --release -p orirl --example profile -- [infer|mm|warm|keep|rank|rankvar|uncached] [n] [preset]`
//! (`keep`: `warm` as the server's final fit runs it, keeping the kept round's choice data)
//! (preset of the simulated patient, default `back_lover`: ~300 choices in 40 sessions;
//! `short_activities`: ~520, a month of a real patient).
//! Prints wall time and, via /proc/thread-self/schedstat, this thread's CPU time per run (up to
//! 20 runs) and their mean over runs 1.. (run 0 also builds the shared lattices).
use std::time::Instant;

use orirl::catalogue::Catalogue;
use orirl::features::Counts;
use orirl::inference::{Estimator, Observation, Settings, infer};
use orirl::ranking::RankerCache;
use orirl::simulator::{SimulatedPatient, Traits};
use orirl::task::Task;
use orirl::trajectory::Trajectory;

fn cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map_or("infer", |s| s.as_str());
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let cat = Catalogue::prehab_rsi();
    let tasks = Task::prehab_tasks(600.0);
    let theta = Traits::preset("back_lover").unwrap().theta();
    let preset = args.get(3).map_or("back_lover", |s| s.as_str());
    let mut p = SimulatedPatient::new(Traits::preset(preset).unwrap(), cat.clone(), 5).unwrap();
    // 41 sessions: `warm` refits on all of them from a model of the first 40 (the nightly job's
    // final fit); the other modes use the first 40.
    let all: Vec<Observation> = (0..41)
        .map(|i| {
            let task = &tasks[i % 6];
            let log = p.run_session(task).record;
            Observation {
                task: task.name.clone(),
                trajectory: Trajectory::from_record(&log, &cat, 600.0).unwrap(),
            }
        })
        .collect();
    let obs = &all[..40];
    let previous = (what == "warm" || what == "keep")
        .then(|| infer(&Settings::default(), &cat, &tasks, obs, &mut |_| {}).unwrap());
    // As the server ranks: a cache of rankers by model.
    let cache = RankerCache::default();
    let (mut wall_rest, mut cpu_rest) = (0.0f64, 0u64);
    for i in 0..n {
        let (w0, c0) = (Instant::now(), cpu_ns());
        match what {
            "infer" | "mm" => {
                let est = if what == "mm" {
                    Estimator::MaxMargin
                } else {
                    Estimator::Likelihood
                };
                let s = Settings::builder().estimator(est).build().unwrap();
                let r = infer(&s, &cat, &tasks, obs, &mut |_| {}).unwrap();
                if i == 0 {
                    eprintln!(
                        "choices {} iterations {} theta[0..4] {:?} alpha {}",
                        r.choices,
                        r.iterations.len(),
                        &r.theta[..4],
                        r.alpha
                    );
                }
                if n <= 20 {
                    eprintln!("  {:?}", r.timings);
                }
            }
            "warm" | "keep" => {
                let from = previous.as_ref().expect("fitted above");
                let from = orirl::inference::StartPoint::from(from);
                let s = Settings::default();
                let r = if what == "keep" {
                    let fit = orirl::inference::infer_keeping_choices;
                    fit(&s, &cat, &tasks, &all, Some(&from), &mut |_| {})
                        .unwrap()
                        .0
                } else {
                    orirl::inference::infer_from(&s, &cat, &tasks, &all, from, &mut |_| {}).unwrap()
                };
                if n <= 20 {
                    eprintln!("  rounds {} {:?}", r.iterations.len(), r.timings);
                }
            }
            "rank" => {
                std::hint::black_box(
                    cache
                        .rank(&cat, &tasks[0], &theta, 1.0, &Counts::default())
                        .unwrap(),
                );
            }
            "uncached" => {
                let mut r = orirl::ranking::Ranker::new(
                    &cat,
                    &tasks[0],
                    &theta,
                    1.0,
                    orirl::planner::PlannerOptions::default(),
                )
                .unwrap();
                std::hint::black_box(r.rank(&Counts::default()).unwrap());
            }
            _ => {
                // A different θ every call: a truly cold ranking.
                let mut th = theta;
                th[0] += i as f64 * 1e-3;
                std::hint::black_box(
                    cache
                        .rank(&cat, &tasks[0], &th, 1.0, &Counts::default())
                        .unwrap(),
                );
            }
        }
        let (wall, cpu) = (w0.elapsed().as_secs_f64() * 1e3, cpu_ns() - c0);
        if i > 0 {
            wall_rest += wall;
            cpu_rest += cpu;
        }
        if n <= 20 || i == 0 {
            println!(
                "{what} run {i}: wall {wall:.2} ms, thread cpu {:.2} ms",
                cpu as f64 / 1e6
            );
        }
    }
    // schedstat advances in scheduler ticks, so one sub-millisecond run can read as 0: the
    // mean over many runs is the figure to quote.
    if n > 1 {
        println!(
            "{what} mean of runs 1..{n}: wall {:.3} ms, thread cpu {:.3} ms",
            wall_rest / (n - 1) as f64,
            cpu_rest as f64 / 1e6 / (n - 1) as f64
        );
    }
}
