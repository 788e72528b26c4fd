//! Shared helpers of the integration tests: simulated patients and their observations.
#![allow(dead_code)]
use orirl::catalogue::Catalogue;
use orirl::inference::Observation;
use orirl::simulator::{SimulatedPatient, Traits};
use orirl::task::Task;
use orirl::trajectory::Trajectory;

/// `n` sessions of a preset patient cycling through the six prehab tasks.
pub fn sessions(preset: &str, seed: u64, n: usize, length: f64) -> (Vec<Task>, Vec<Observation>) {
    let tasks = Task::prehab_tasks(length);
    let cat = Catalogue::prehab_rsi();
    let mut p = SimulatedPatient::new(Traits::preset(preset).unwrap(), cat.clone(), seed).unwrap();
    let obs = (0..n)
        .map(|i| {
            let task = &tasks[i % tasks.len()];
            let log = p.run_session(task).record;
            Observation {
                task: task.name.clone(),
                trajectory: Trajectory::from_record(&log, &cat, length).unwrap(),
            }
        })
        .collect();
    (tasks, obs)
}
