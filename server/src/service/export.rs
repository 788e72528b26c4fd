//! Exports of a patient's data in standard forms: the clinical record as a FHIR R4 Bundle
//! (the patient's therapists only; audited as an `export` of the patient, format `fhir_r4`).
//! The Bundle itself is built by [`crate::export::fhir`] from what is read here.
use std::collections::HashMap;

use serde_json::Value;
use sqlx::AnyConnection;

use super::PatientGuard;
use crate::auth::access::PatientAction;
use crate::db;
use crate::domain::{Action, Entity, Timestamp};
use crate::error::Result;
use crate::export::fhir::{self, GoalFacts, ModelFacts, Record};
use crate::inference::engine::{CATALOGUE, stored_result};
use crate::reports::preference::model_preference_report;

/// The patient's record as a FHIR R4 `Bundle` (type `collection`).
pub async fn fhir_bundle(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<Value> {
    guard
        .read(
            conn,
            PatientAction::ExportRecord,
            Action::Export,
            Entity::Patient,
            Some("fhir_r4".into()),
        )
        .await?;
    let patient = guard.patient()?.clone();
    let id = guard.patient_id();
    let mut goals = vec![];
    for goal in db::goals::list_for_patient(conn, id).await? {
        let advice_set_title = db::advice_sets::get(conn, &goal.advice_set)
            .await?
            .map_or_else(|| goal.advice_set.clone(), |a| a.title);
        goals.push(GoalFacts {
            goal,
            advice_set_title,
        });
    }
    let sessions = db::sessions::list_stored_for_patient(conn, id).await?;
    let option_titles: HashMap<String, String> = db::catalogue::list_options(conn, CATALOGUE)
        .await?
        .into_iter()
        .map(|o| (o.id, o.title))
        .collect();
    let model = db::models::current(conn, id).await?.map(|row| {
        let result = stored_result(&row);
        ModelFacts {
            version: row.summary.version,
            estimator: row.summary.estimator.clone(),
            created_at: row.summary.created_at,
            session_ids: row.session_ids.0.clone(),
            contrasts: model_preference_report(result, 0).all,
            k: result.k.iter().map(|(s, k)| (s.clone(), *k)).collect(),
        }
    });
    Ok(fhir::bundle(&Record {
        patient,
        goals,
        sessions,
        option_titles,
        model,
        exported_at: Timestamp::now(),
    }))
}
