//! The agent's main loop: recover, sync, run sessions, drain the outbox.
use std::io::{BufRead, Write};
use std::time::{Duration, Instant};

use protocol::Plan;
use uuid::Uuid;

use crate::client::Client;
use crate::clock::Clock;
use crate::config::{RunArgs, Settings};
use crate::datadir::DataDir;
use crate::error::{AgentError, Result};
use crate::interpreter;
use crate::journal::{self, Journal, SessionHeader};
use crate::outbox::Outbox;
use crate::patient::Patient;
use crate::patient::interactive::Terminal;
use crate::patient::simulated::{Simulated, load_traits};
use crate::sync::{SyncSettings, Syncer};

/// Shortest sleep of the loop, so a clock edge can never make it spin.
const MIN_NAP: Duration = Duration::from_millis(20);

/// Who the sessions are run with.
enum Front<R, W> {
    /// Nobody: only keep in sync.
    Idle,
    /// A person at the terminal.
    Terminal(Terminal<R, W>),
    /// A simulated patient.
    Simulated(Box<Simulated>),
}

/// Open the data directory, lock it and turn any journal a crash left into an `aborted` log.
fn open(settings: &Settings) -> Result<(DataDir, crate::datadir::DirLock)> {
    let dir = DataDir::open(&settings.data_dir)?;
    let lock = dir.lock()?;
    let recovered = journal::recover(&dir, &Outbox::new(&dir))
        .map_err(|e| AgentError::data_dir(dir.journal_dir(), e))?;
    for id in &recovered {
        eprintln!(
            "robot-agent: session {id} was cut off; queued as aborted with what was recorded"
        );
    }
    Ok((dir, lock))
}

fn syncer(settings: &Settings, dir: &DataDir) -> Result<Syncer> {
    let url = settings.server_url()?;
    let token = settings.token()?;
    let client = Client::new(url, &token, settings.timeout)?;
    let sync = SyncSettings {
        poll: settings.poll,
        heartbeat: settings.heartbeat,
        backoff_base: Duration::from_secs(1).min(settings.max_backoff),
        backoff_cap: settings.max_backoff,
    };
    Ok(Syncer::new(client, dir, sync))
}

/// `robot-agent sync`: one round, then report. Fails with [`AgentError::Queued`] when logs remain.
pub fn sync_once(settings: &Settings) -> Result<()> {
    let (dir, _lock) = open(settings)?;
    let mut sync = syncer(settings, &dir)?;
    sync.tick()?;
    let left = sync
        .outbox()
        .len()
        .map_err(|e| AgentError::data_dir(dir.outbox_dir(), e))?;
    match sync.plan() {
        Some(p) => eprintln!("robot-agent: plan version {}", p.plan.plan_version),
        None => eprintln!("robot-agent: no plan yet"),
    }
    if left > 0 {
        Err(AgentError::Queued(left))
    } else {
        Ok(())
    }
}

/// `robot-agent run` with the process's own terminal.
pub fn run(settings: &Settings, args: &RunArgs) -> Result<()> {
    let stdin = std::io::stdin();
    run_with_io(settings, args, stdin.lock(), std::io::stdout())
}

/// `robot-agent run` with injected streams for the interactive patient.
pub fn run_with_io<R: BufRead, W: Write>(
    settings: &Settings,
    args: &RunArgs,
    input: R,
    output: W,
) -> Result<()> {
    // Check everything that can be wrong with the configuration before touching the disk.
    let mut front = if args.interactive {
        Front::Terminal(Terminal::new(input, output).with_menu_size(settings.menu_size))
    } else if let Some(spec) = &args.simulate {
        let traits = load_traits(spec)?;
        let seed = args.seed.unwrap_or_else(rand::random);
        Front::Simulated(Box::new(Simulated::new(traits, seed)))
    } else {
        Front::Idle
    };
    if !(args.speed.is_finite() && args.speed > 0.0) {
        return Err(AgentError::BadConfig(format!(
            "--speed must be positive, got {}",
            args.speed
        )));
    }
    settings.server_url()?;
    settings.token()?;
    let (dir, _lock) = open(settings)?;
    let mut sync = syncer(settings, &dir)?;

    let mut done: u64 = 0;
    let mut said: Option<String> = None;
    let mut say_once = |msg: String| {
        if said.as_deref() != Some(msg.as_str()) {
            eprintln!("robot-agent: {msg}");
            said = Some(msg);
        }
    };
    loop {
        sync.tick()?;
        if args.sessions.is_some_and(|n| done >= n) {
            break;
        }
        if matches!(front, Front::Idle) {
            nap(sync.until_next());
            continue;
        }
        match sync.plan() {
            None => {
                say_once("waiting for a first plan from the server".into());
                nap(sync.until_next());
                continue;
            }
            Some(c) => {
                if let Err(why) = interpreter::runnable(&c.plan) {
                    say_once(format!(
                        "plan version {}: {why}; idling",
                        c.plan.plan_version
                    ));
                    nap(sync.until_next());
                    continue;
                }
            }
        }
        if let Front::Terminal(t) = &mut front {
            let advice = sync
                .plan()
                .and_then(|c| c.plan.goal.as_ref())
                .map_or("", |g| g.advice_text.as_str());
            if !t
                .ask_start(advice)
                .map_err(|e| AgentError::Internal(format!("terminal: {e}")))?
            {
                break;
            }
            // The person may have left the prompt waiting for hours: pick up a newer plan first.
            sync.tick()?;
        }
        // Take the plan now and keep this copy for the whole session: a plan changes only between
        // sessions.
        let Some(plan) = sync.plan().map(|c| c.plan.clone()) else {
            continue;
        };
        if let Err(why) = interpreter::runnable(&plan) {
            if let Front::Terminal(t) = &mut front {
                let _ = t.say(&format!("There is no session planned for today ({why})."));
            }
            say_once(format!("plan version {}: {why}; idling", plan.plan_version));
            nap(sync.until_next());
            continue;
        }
        let patient: &mut dyn Patient = match &mut front {
            Front::Terminal(t) => t,
            Front::Simulated(s) => s.as_mut(),
            Front::Idle => unreachable!("handled above"),
        };
        let log = run_one(&dir, &plan, patient, args.speed)?;
        done += 1;
        eprintln!(
            "robot-agent: session {done}{} {} done: {} activities, {:.0} s, {} (plan {}); queued for upload",
            args.sessions.map(|n| format!("/{n}")).unwrap_or_default(),
            log.session_id,
            log.activities.len(),
            log.activities.iter().map(|a| a.duration_s).sum::<f64>(),
            log.end_reason.as_str(),
            plan.plan_version,
        );
        sync.heartbeat_soon();
        if args.session_gap > 0.0 && args.sessions.is_none_or(|n| done < n) {
            Clock::new(args.speed).sleep(args.session_gap);
        }
    }
    drain(
        &mut sync,
        &dir,
        Duration::from_secs_f64(args.drain_secs.max(0.0)),
    )
}

/// Run one session of `plan` and queue its log durably.
pub fn run_one(
    dir: &DataDir,
    plan: &Plan,
    patient: &mut dyn Patient,
    speed: f64,
) -> Result<protocol::SessionLog> {
    let (goal, _) = interpreter::runnable(plan).map_err(|e| AgentError::Internal(e.to_string()))?;
    let clock = Clock::new(speed);
    let header = SessionHeader {
        session_id: Uuid::new_v4(),
        goal_id: goal.goal_id,
        goal_version: goal.goal_version,
        plan_version: plan.plan_version,
        started_at: clock.now(),
    };
    let mut journal =
        Journal::begin(dir, &header).map_err(|e| AgentError::data_dir(dir.journal_dir(), e))?;
    let log = interpreter::run_session(plan, &header, patient, &clock, &mut journal)
        .map_err(|e| AgentError::Internal(e.to_string()))?;
    Outbox::new(dir)
        .enqueue(&log)
        .map_err(|e| AgentError::data_dir(dir.outbox_dir(), e))?;
    journal
        .finish()
        .map_err(|e| AgentError::data_dir(dir.journal_dir(), e))?;
    Ok(log)
}

/// Keep uploading until the outbox is empty or `limit` passes.
fn drain(sync: &mut Syncer, dir: &DataDir, limit: Duration) -> Result<()> {
    let deadline = Instant::now() + limit;
    loop {
        let left = sync
            .outbox()
            .len()
            .map_err(|e| AgentError::data_dir(dir.outbox_dir(), e))?;
        if left == 0 {
            return Ok(());
        }
        let now = Instant::now();
        if now >= deadline {
            return Err(AgentError::Queued(left));
        }
        nap(sync.until_next().min(deadline - now));
        sync.tick()?;
    }
}

fn nap(d: Duration) {
    std::thread::sleep(d.max(MIN_NAP));
}
