//! A patient's clinical record as a FHIR R4 `Bundle` of type `collection` (issue 17).
//!
//! What goes in, and how it is coded:
//!
//! - `Patient`: name, birth date, time zone (the core `timezone` extension), active unless
//!   archived; identified by our patient id.
//! - one `Goal` per goal, as its version in force now (`meta.versionId` is our version number):
//!   lifecycle status from the goal's status, the advice set and advice text as description,
//!   targets for the session length (LOINC 55411-3 "Exercise duration", UCUM `min`) and the
//!   sessions per day (UCUM `/d`), the end date as the targets' due date.
//! - one `CarePlan`: the goals, and one activity per goal whose outcomes are the observations
//!   of the sessions run under it, scheduled as the goal says (frequency per day, minutes).
//! - one `Observation` per robot session (category `therapy`): the active minutes as value
//!   (LOINC 55411-3, UCUM `min`), each activity done as a component in order (the option as
//!   code, its minutes as value), and the end reason as a component.
//! - one `Observation` for the current model: each preference contrast of θ (the preference
//!   report's, in reward units) and K per advice set as components, derived from the session
//!   observations it learned from.
//!
//! Where no standard code exists the product's own code systems under [`CODE_SYSTEM_BASE`] are
//! used (named in the README). References between entries are `urn:uuid:` full URLs, so the
//! Bundle stands alone.
use std::collections::HashMap;

use protocol::EndReason;
use serde_json::{Value, json};
use sha2::{Digest, Sha256};
use uuid::Uuid;

use crate::db::goals::Goal;
use crate::db::patients::Patient;
use crate::db::sessions::StoredSession;
use crate::domain::{GoalStatus, SessionId, Timestamp};
use crate::reports::preference::Statement;

/// Base URI of the product's own code systems and identifier systems.
pub const CODE_SYSTEM_BASE: &str = "https://robota.example/fhir";
/// The product's concepts that have no standard code (observation codes, components).
pub const CODE_SYSTEM: &str = "https://robota.example/fhir/CodeSystem/robota";
/// Catalogue options (activities), coded by option id (`back.standing`).
pub const ACTIVITY_SYSTEM: &str = "https://robota.example/fhir/CodeSystem/activity";
/// Advice sets, coded by key (`pelvic_tilt`).
pub const ADVICE_SET_SYSTEM: &str = "https://robota.example/fhir/CodeSystem/advice-set";
/// How a session ended (`time_budget`, `patient_stopped`, `aborted`).
pub const END_REASON_SYSTEM: &str = "https://robota.example/fhir/CodeSystem/end-reason";

const LOINC: &str = "http://loinc.org";
const UCUM: &str = "http://unitsofmeasure.org";
const SNOMED: &str = "http://snomed.info/sct";
const OBSERVATION_CATEGORY: &str = "http://terminology.hl7.org/CodeSystem/observation-category";
const GOAL_ACHIEVEMENT: &str = "http://terminology.hl7.org/CodeSystem/goal-achievement";
const TIMEZONE_EXTENSION: &str = "http://hl7.org/fhir/StructureDefinition/timezone";

/// A goal with the title of its advice set.
pub struct GoalFacts {
    pub goal: Goal,
    pub advice_set_title: String,
}

/// The current model, as the export needs it.
pub struct ModelFacts {
    pub version: i64,
    pub estimator: String,
    pub created_at: Timestamp,
    pub session_ids: Vec<SessionId>,
    /// The preference report's contrasts (every one, in its fixed order).
    pub contrasts: Vec<Statement>,
    /// K by advice set.
    pub k: Vec<(String, f64)>,
}

/// Everything one export reads.
pub struct Record {
    pub patient: Patient,
    pub goals: Vec<GoalFacts>,
    /// Oldest first.
    pub sessions: Vec<StoredSession>,
    /// Option id → title, for display.
    pub option_titles: HashMap<String, String>,
    pub model: Option<ModelFacts>,
    pub exported_at: Timestamp,
}

/// A UUID derived from a name, so that the same record exports under the same full URLs.
fn derived_uuid(name: &str) -> Uuid {
    let digest = Sha256::digest(name.as_bytes());
    let mut bytes = [0u8; 16];
    bytes.copy_from_slice(&digest[..16]);
    // Version 8 (custom), RFC 9562 variant.
    bytes[6] = (bytes[6] & 0x0f) | 0x80;
    bytes[8] = (bytes[8] & 0x3f) | 0x80;
    Uuid::from_bytes(bytes)
}

fn urn(id: Uuid) -> String {
    format!("urn:uuid:{id}")
}

fn reference(id: Uuid) -> Value {
    json!({ "reference": urn(id) })
}

fn coding(system: &str, code: &str, display: &str) -> Value {
    json!({ "system": system, "code": code, "display": display })
}

fn minutes(seconds: f64) -> Value {
    json!({ "value": seconds / 60.0, "unit": "min", "system": UCUM, "code": "min" })
}

fn exercise_duration() -> Value {
    coding(LOINC, "55411-3", "Exercise duration")
}

fn therapy_category() -> Value {
    json!([{ "coding": [coding(OBSERVATION_CATEGORY, "therapy", "Therapy")] }])
}

fn time(t: time::OffsetDateTime) -> String {
    Timestamp(t).to_string()
}

/// FHIR `Goal.lifecycleStatus` (and `achievementStatus`) of our status.
fn lifecycle(status: GoalStatus) -> (&'static str, Option<&'static str>) {
    match status {
        GoalStatus::Active => ("active", None),
        GoalStatus::Paused => ("on-hold", None),
        GoalStatus::Achieved => ("completed", Some("achieved")),
        GoalStatus::Cancelled => ("cancelled", None),
    }
}

/// FHIR `CarePlan.activity.detail.status` of a goal's status.
fn activity_status(status: GoalStatus) -> &'static str {
    match status {
        GoalStatus::Active => "in-progress",
        GoalStatus::Paused => "on-hold",
        GoalStatus::Achieved => "completed",
        GoalStatus::Cancelled => "cancelled",
    }
}

fn end_reason(r: EndReason) -> (&'static str, &'static str) {
    match r {
        EndReason::TimeBudget => ("time_budget", "Session length reached"),
        EndReason::PatientStopped => ("patient_stopped", "Patient chose to stop"),
        EndReason::Aborted => ("aborted", "Aborted"),
    }
}

/// The Bundle of `record`.
pub fn bundle(record: &Record) -> Value {
    let p = &record.patient;
    let patient_id = p.id.0;
    let care_plan_id = derived_uuid(&format!("careplan:{patient_id}"));
    let session_obs = |id: &Uuid| derived_uuid(&format!("session:{id}"));
    let mut entries = vec![];

    let mut patient = json!({
        "resourceType": "Patient",
        "id": patient_id.to_string(),
        "identifier": [{ "system": format!("{CODE_SYSTEM_BASE}/sid/patient"), "value": patient_id.to_string() }],
        "active": p.archived_at.is_none(),
        "name": [{ "text": p.display_name }],
        "extension": [{ "url": TIMEZONE_EXTENSION, "valueCode": p.timezone }],
    });
    if let Some(dob) = &p.date_of_birth {
        patient["birthDate"] = json!(dob);
    }
    entries.push((patient_id, patient));

    // The sessions under each goal, for the care plan's activities.
    let mut by_goal: HashMap<Uuid, Vec<Value>> = HashMap::new();
    for s in &record.sessions {
        by_goal
            .entry(s.log.goal_id)
            .or_default()
            .push(reference(session_obs(&s.log.session_id)));
    }

    let mut goal_refs = vec![];
    let mut activities = vec![];
    for facts in &record.goals {
        let g = &facts.goal;
        let v = &g.current;
        let (lifecycle_status, achievement) = lifecycle(g.status);
        let advice = coding(ADVICE_SET_SYSTEM, &g.advice_set, &facts.advice_set_title);
        let mut length = json!({
            "measure": { "coding": [exercise_duration()] },
            "detailQuantity": minutes(v.session_length_s),
        });
        let mut per_day = json!({
            "measure": { "coding": [coding(CODE_SYSTEM, "sessions-per-day", "Robot sessions per day")] },
            "detailQuantity": { "value": v.sessions_per_day, "unit": "per day", "system": UCUM, "code": "/d" },
        });
        if let Some(end) = &v.end_date {
            length["dueDate"] = json!(end);
            per_day["dueDate"] = json!(end);
        }
        let mut goal = json!({
            "resourceType": "Goal",
            "id": g.id.0.to_string(),
            "meta": { "versionId": v.version.to_string(), "lastUpdated": v.created_at.to_string() },
            "identifier": [{ "system": format!("{CODE_SYSTEM_BASE}/sid/goal"), "value": g.id.0.to_string() }],
            "lifecycleStatus": lifecycle_status,
            "category": [{ "coding": [coding("http://terminology.hl7.org/CodeSystem/goal-category", "physiotherapy", "Physiotherapy")] }],
            "description": { "coding": [advice], "text": v.advice_text },
            "subject": reference(patient_id),
            "startDate": v.start_date,
            "target": [length, per_day],
            "statusDate": &v.created_at.to_string()[..10],
            "note": [{ "text": format!(
                "Break prompt after {} s of activity; priority {} of 100.",
                v.break_time_s, v.priority
            ) }],
        });
        if let Some(a) = achievement {
            goal["achievementStatus"] =
                json!({ "coding": [coding(GOAL_ACHIEVEMENT, a, "Achieved")] });
        }
        goal_refs.push(reference(g.id.0));
        let mut activity = json!({
            "detail": {
                "kind": "Task",
                "code": { "coding": [
                    coding(SNOMED, "229065009", "Exercise therapy"),
                    coding(ADVICE_SET_SYSTEM, &g.advice_set, &facts.advice_set_title),
                ] },
                "goal": [reference(g.id.0)],
                "status": activity_status(g.status),
                "scheduledTiming": { "repeat": {
                    "frequency": v.sessions_per_day, "period": 1, "periodUnit": "d",
                    "duration": v.session_length_s / 60.0, "durationUnit": "min",
                } },
                "description": v.advice_text,
            },
        });
        // FHIR has no empty arrays: a goal without sessions has no outcomes.
        if let Some(outcomes) = by_goal.remove(&g.id.0) {
            activity["outcomeReference"] = json!(outcomes);
        }
        activities.push(activity);
        entries.push((g.id.0, goal));
    }
    let any_active = record
        .goals
        .iter()
        .any(|g| g.goal.status == GoalStatus::Active);
    let mut care_plan = json!({
        "resourceType": "CarePlan",
        "id": care_plan_id.to_string(),
        "status": if any_active { "active" } else { "on-hold" },
        "intent": "plan",
        "title": "Robot-assisted occupational therapy",
        "subject": reference(patient_id),
    });
    if !goal_refs.is_empty() {
        care_plan["goal"] = json!(goal_refs);
        care_plan["activity"] = json!(activities);
    }
    entries.push((care_plan_id, care_plan));

    for s in &record.sessions {
        let log = &s.log;
        let active: f64 = log.activities.iter().map(|a| a.duration_s).sum();
        let mut components: Vec<Value> = log
            .activities
            .iter()
            .map(|a| {
                let title = record
                    .option_titles
                    .get(&a.option)
                    .map_or(a.option.as_str(), String::as_str);
                json!({
                    "code": { "coding": [coding(ACTIVITY_SYSTEM, &a.option, title)] },
                    "valueQuantity": minutes(a.duration_s),
                })
            })
            .collect();
        let (code, display) = end_reason(log.end_reason);
        components.push(json!({
            "code": { "coding": [coding(CODE_SYSTEM, "end-reason", "Why the session ended")] },
            "valueCodeableConcept": { "coding": [coding(END_REASON_SYSTEM, code, display)] },
        }));
        let id = session_obs(&log.session_id);
        entries.push((
            id,
            json!({
                "resourceType": "Observation",
                "id": id.to_string(),
                "identifier": [{ "system": format!("{CODE_SYSTEM_BASE}/sid/session"), "value": log.session_id.to_string() }],
                "basedOn": [reference(care_plan_id)],
                "status": "final",
                "category": therapy_category(),
                "code": { "coding": [
                    exercise_duration(),
                    coding(CODE_SYSTEM, "robot-session", "Robot-assisted exercise session"),
                ], "text": format!("Robot session ({})", s.advice_set) },
                "subject": reference(patient_id),
                "effectivePeriod": { "start": time(log.started_at), "end": time(log.ended_at) },
                "issued": s.received_at.to_string(),
                "performer": [reference(patient_id)],
                "valueQuantity": minutes(active),
                "component": components,
            }),
        ));
    }

    if let Some(m) = &record.model {
        let id = derived_uuid(&format!("model:{patient_id}:{}", m.version));
        let mut components: Vec<Value> = m
            .contrasts
            .iter()
            .map(|c| {
                json!({
                    "code": { "coding": [coding(CODE_SYSTEM, &format!("contrast.{}", c.key), &c.text)] },
                    "valueQuantity": { "value": c.weight, "unit": "reward weight" },
                })
            })
            .collect();
        for (set, k) in &m.k {
            components.push(json!({
                "code": { "coding": [
                    coding(CODE_SYSTEM, "motivation-k", "Motivation k (weight of the advice reward)"),
                    coding(ADVICE_SET_SYSTEM, set, set),
                ] },
                "valueQuantity": { "value": k, "unit": "k" },
            }));
        }
        let known: std::collections::HashSet<Uuid> =
            record.sessions.iter().map(|s| s.log.session_id).collect();
        let derived: Vec<Value> = m
            .session_ids
            .iter()
            .filter(|s| known.contains(&s.0))
            .map(|s| reference(session_obs(&s.0)))
            .collect();
        let mut obs = json!({
            "resourceType": "Observation",
            "id": id.to_string(),
            "identifier": [{ "system": format!("{CODE_SYSTEM_BASE}/sid/model"), "value": format!("{patient_id}/{}", m.version) }],
            "status": "final",
            "category": therapy_category(),
            "code": { "coding": [coding(CODE_SYSTEM, "preference-model", "Learned exercise preferences and motivation")],
                      "text": format!("Preference model version {}", m.version) },
            "subject": reference(patient_id),
            "effectiveDateTime": m.created_at.to_string(),
            "method": { "coding": [coding(CODE_SYSTEM, &format!("estimator.{}", m.estimator), &m.estimator)] },
            "note": [{ "text": "Contrasts are relative weights in reward units (a group against the average group, a duration against the average duration), learned from the patient's own choices; k weighs the therapist's advice in the patient's reward (1 = the prior)." }],
            "component": components,
        });
        if !derived.is_empty() {
            obs["derivedFrom"] = json!(derived);
        }
        entries.push((id, obs));
    }

    json!({
        "resourceType": "Bundle",
        "id": derived_uuid(&format!("bundle:{patient_id}:{}", record.exported_at)).to_string(),
        "meta": { "lastUpdated": record.exported_at.to_string() },
        "type": "collection",
        "timestamp": record.exported_at.to_string(),
        "entry": entries
            .into_iter()
            .map(|(id, resource)| json!({ "fullUrl": urn(id), "resource": resource }))
            .collect::<Vec<_>>(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_ids_are_stable_version_8_uuids() {
        let a = derived_uuid("careplan:x");
        assert_eq!(a, derived_uuid("careplan:x"));
        assert_ne!(a, derived_uuid("careplan:y"));
        assert_eq!(a.get_version_num(), 8);
    }

    #[test]
    fn statuses_map_to_fhir_lifecycle_codes() {
        assert_eq!(lifecycle(GoalStatus::Paused), ("on-hold", None));
        assert_eq!(
            lifecycle(GoalStatus::Achieved),
            ("completed", Some("achieved"))
        );
    }
}
