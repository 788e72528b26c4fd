//! Whether the patient's choices changed recently (the current model's drift check), as the
//! patient page and the report show it: plain words for everyone who reads the care report,
//! the evidence in numbers for those who read the model's diagnostics (therapists).
use sqlx::AnyConnection;

use super::PatientGuard;
use crate::auth::access::PatientAction;
use crate::db;
use crate::domain::{Action, Entity};
use crate::error::Result;
use crate::reports::drift::{DriftFlag, flag};

/// The current model's drift flag (`None`: no model, a version from before drift checks, or
/// nothing to tell this reader). A clinical read, audited as the `drift` report.
pub async fn current(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<Option<DriftFlag>> {
    guard
        .read(
            conn,
            PatientAction::ReadClinical,
            Action::Read,
            Entity::Report,
            Some("drift".into()),
        )
        .await?;
    let Some(row) = db::drift::current(conn, guard.patient_id()).await? else {
        return Ok(None);
    };
    let timezone = guard.patient()?.timezone.clone();
    let diagnostics = guard.may(PatientAction::ReadDiagnostics);
    Ok(flag(&row.check, row.since_at, &timezone, diagnostics))
}
