//! `robot-agent status`: what is cached, what is queued, when the server was last reached.
//!
//! Reads the data directory only (no lock, no network), so it works while an agent runs.
use std::fs;

use serde::Serialize;
use time::OffsetDateTime;
use time::format_description::well_known::Rfc3339;

use crate::datadir::DataDir;
use crate::outbox::Outbox;
use crate::{plan_cache, state};

/// A snapshot of the agent's data directory.
#[derive(Debug, Clone, Serialize)]
pub struct Status {
    /// The data directory.
    pub data_dir: String,
    /// Cached plan version.
    pub plan_version: Option<i64>,
    /// Cached plan's goal (advice set and version).
    pub goal: Option<String>,
    /// When the cached plan was fetched.
    #[serde(with = "time::serde::rfc3339::option")]
    pub plan_fetched_at: Option<OffsetDateTime>,
    /// Why the cached plan could not be read, if it could not.
    pub plan_error: Option<String>,
    /// Logs waiting for upload.
    pub queued_sessions: usize,
    /// Logs the server refused.
    pub rejected_sessions: usize,
    /// Journals of sessions cut off (uploaded as `aborted` by the next run).
    pub interrupted_sessions: usize,
    /// Last successful server exchange.
    #[serde(with = "time::serde::rfc3339::option")]
    pub last_contact: Option<OffsetDateTime>,
    /// Last acknowledged upload.
    #[serde(with = "time::serde::rfc3339::option")]
    pub last_upload: Option<OffsetDateTime>,
    /// Logs acknowledged over the agent's life.
    pub sessions_uploaded: u64,
    /// The latest failure.
    pub last_error: Option<String>,
    /// The latest refused plan.
    pub refused_plan: Option<String>,
}

/// Read the status of `dir`.
pub fn read(dir: &DataDir) -> std::io::Result<Status> {
    let ob = Outbox::new(dir);
    let st = state::load(dir);
    let (cached, plan_error) = match plan_cache::load(dir) {
        Ok(c) => (c, None),
        Err(e) => (None, Some(e.to_string())),
    };
    let interrupted = match fs::read_dir(dir.journal_dir()) {
        Ok(rd) => rd
            .filter_map(|e| e.ok())
            .filter(|e| e.path().extension().is_some_and(|x| x == "jsonl"))
            .count(),
        Err(_) => 0,
    };
    Ok(Status {
        data_dir: dir.root().display().to_string(),
        plan_version: cached.as_ref().map(|c| c.plan.plan_version),
        goal: cached
            .as_ref()
            .and_then(|c| c.plan.goal.as_ref())
            .map(|g| format!("{} (goal version {})", g.advice_set, g.goal_version)),
        plan_fetched_at: cached.as_ref().map(|c| c.fetched_at),
        plan_error,
        queued_sessions: ob.len()?,
        rejected_sessions: ob.rejected_count()?,
        interrupted_sessions: interrupted,
        last_contact: st.last_contact,
        last_upload: st.last_upload,
        sessions_uploaded: st.sessions_uploaded,
        last_error: st.last_error,
        refused_plan: st.refused_plan,
    })
}

fn when(t: Option<OffsetDateTime>) -> String {
    let Some(t) = t else { return "never".into() };
    let ago = (OffsetDateTime::now_utc() - t).whole_seconds().max(0);
    let ago = match ago {
        s if s < 120 => format!("{s} s ago"),
        s if s < 7200 => format!("{} min ago", s / 60),
        s => format!("{} h ago", s / 3600),
    };
    format!("{} ({ago})", t.format(&Rfc3339).unwrap_or_default())
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "data directory:      {}", self.data_dir)?;
        match (self.plan_version, &self.plan_error) {
            (Some(v), _) => writeln!(
                f,
                "cached plan:         version {v}, {}, fetched {}",
                self.goal.as_deref().unwrap_or("no active goal"),
                when(self.plan_fetched_at)
            )?,
            (None, Some(e)) => writeln!(f, "cached plan:         unreadable ({e})")?,
            (None, None) => writeln!(f, "cached plan:         none")?,
        }
        writeln!(f, "queued sessions:     {}", self.queued_sessions)?;
        if self.interrupted_sessions > 0 {
            writeln!(
                f,
                "interrupted:         {} (sent as aborted on the next run)",
                self.interrupted_sessions
            )?;
        }
        if self.rejected_sessions > 0 {
            writeln!(
                f,
                "rejected sessions:   {} (see {}/rejected)",
                self.rejected_sessions, self.data_dir
            )?;
        } else {
            writeln!(f, "rejected sessions:   0")?;
        }
        writeln!(f, "sessions uploaded:   {}", self.sessions_uploaded)?;
        writeln!(f, "last server contact: {}", when(self.last_contact))?;
        writeln!(f, "last upload:         {}", when(self.last_upload))?;
        if let Some(e) = &self.last_error {
            writeln!(f, "last error:          {e}")?;
        }
        if let Some(p) = &self.refused_plan {
            writeln!(f, "refused plan:        {p}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::outbox::tests::log;
    use crate::plan_cache::{CachedPlan, tests::plan};

    #[test]
    fn status_counts_queued_sessions_and_names_the_cached_plan() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = DataDir::open(tmp.path()).unwrap();
        let ob = Outbox::new(&dir);
        ob.enqueue(&log(OffsetDateTime::now_utc() - time::Duration::hours(1)))
            .unwrap();
        ob.enqueue(&log(OffsetDateTime::now_utc() - time::Duration::hours(1)))
            .unwrap();
        plan_cache::store(
            &dir,
            &CachedPlan {
                plan: plan(4),
                etag: None,
                fetched_at: OffsetDateTime::now_utc(),
            },
        )
        .unwrap();
        let s = read(&dir).unwrap();
        assert_eq!((s.queued_sessions, s.plan_version), (2, Some(4)));
        let text = s.to_string();
        assert!(text.contains("queued sessions:     2"), "{text}");
        assert!(
            text.contains("version 4, pelvic_tilt (goal version 1)"),
            "{text}"
        );
        assert!(text.contains("last server contact: never"), "{text}");
    }
}
