//! Patients: create, read, update, archive (never deleted), staff links, audit.
use robota_e2e::{assert_error, spawn_app};
use serde_json::{Value, json};

#[tokio::test]
async fn a_therapist_creates_a_patient_and_is_linked_to_it() {
    let app = spawn_app().await;
    let r = app
        .post(
            "/api/v1/patients",
            &app.therapist.token,
            &json!({ "display_name": "Eva", "date_of_birth": "1970-05-05", "timezone": "Europe/Amsterdam" }),
        )
        .await;
    assert_eq!(r.status(), 201);
    let p: Value = r.json().await.unwrap();
    let id = p["id"].as_str().unwrap();
    let list: Vec<Value> = app
        .get("/api/v1/patients", &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert!(list.iter().any(|x| x["id"] == id));
    assert_eq!(list.len(), 2);
    let staff: Vec<Value> = app
        .get(
            &format!("/api/v1/patients/{id}/staff"),
            &app.therapist.token,
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(staff.len(), 1);
    assert_eq!(staff[0]["username"], "therapist");
}

#[tokio::test]
async fn patient_fields_are_validated_by_name() {
    let app = spawn_app().await;
    for (body, field) in [
        (json!({ "display_name": "" }), "display_name"),
        (
            json!({ "display_name": "X", "date_of_birth": "05/05/1970" }),
            "date_of_birth",
        ),
        (
            json!({ "display_name": "X", "date_of_birth": "2999-01-01" }),
            "date_of_birth",
        ),
        (
            json!({ "display_name": "X", "date_of_birth": "1899-12-31" }),
            "date_of_birth",
        ),
        (
            json!({ "display_name": "X", "date_of_birth": "0000-01-01" }),
            "date_of_birth",
        ),
        (
            json!({ "display_name": "X", "timezone": "not a zone!" }),
            "timezone",
        ),
    ] {
        let r = app
            .post("/api/v1/patients", &app.therapist.token, &body)
            .await;
        assert_error(r, 422, field).await;
    }
    let r = app
        .post(
            "/api/v1/patients",
            &app.therapist.token,
            &json!({ "display_name": "X", "shoe_size": 9 }),
        )
        .await;
    assert_eq!(r.status(), 400);
}

#[tokio::test]
async fn caregivers_cannot_add_patients() {
    let app = spawn_app().await;
    let r = app
        .post(
            "/api/v1/patients",
            &app.caregiver.token,
            &json!({ "display_name": "X" }),
        )
        .await;
    assert_eq!(r.status(), 403);
}

#[tokio::test]
async fn a_patient_is_updated_and_archived_but_never_deleted() {
    let app = spawn_app().await;
    let path = format!("/api/v1/patients/{}", app.a.patient_id);
    let r = app
        .patch(
            &path,
            &app.therapist.token,
            &json!({ "notes": "Prefers mornings" }),
        )
        .await;
    assert_eq!(r.status(), 200);
    assert_eq!(
        r.json::<Value>().await.unwrap()["notes"],
        "Prefers mornings"
    );
    let r = app
        .post(&format!("{path}/archive"), &app.therapist.token, &json!({}))
        .await;
    assert_eq!(r.status(), 200);
    assert!(r.json::<Value>().await.unwrap()["archived_at"].is_string());
    // Archived: gone from the default list, still readable, still in the database.
    let list: Vec<Value> = app
        .get("/api/v1/patients", &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert!(list.is_empty());
    let list: Vec<Value> = app
        .get("/api/v1/patients?archived=true", &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(list.len(), 1);
    assert_eq!(app.get(&path, &app.therapist.token).await.status(), 200);
    assert_eq!(app.count("patients").await, 2);
    assert_eq!(app.delete(&path, &app.admin.token).await.status(), 405);
}

#[tokio::test]
async fn admin_links_and_unlinks_staff() {
    let app = spawn_app().await;
    let path = format!("/api/v1/patients/{}/staff", app.b.patient_id);
    assert_eq!(
        app.get(
            &format!("/api/v1/patients/{}", app.b.patient_id),
            &app.caregiver.token
        )
        .await
        .status(),
        404
    );
    let r = app
        .post(
            &path,
            &app.admin.token,
            &json!({ "user_id": app.caregiver.user_id }),
        )
        .await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.json::<Vec<Value>>().await.unwrap().len(), 3);
    assert_eq!(
        app.get(
            &format!("/api/v1/patients/{}", app.b.patient_id),
            &app.caregiver.token
        )
        .await
        .status(),
        200
    );
    let r = app
        .delete(
            &format!("{path}/{}", app.caregiver.user_id),
            &app.admin.token,
        )
        .await;
    assert_eq!(r.status(), 204);
    assert_eq!(
        app.get(
            &format!("/api/v1/patients/{}", app.b.patient_id),
            &app.caregiver.token
        )
        .await
        .status(),
        404
    );
    let r = app
        .post(&path, &app.admin.token, &json!({ "user_id": "nobody" }))
        .await;
    assert_eq!(r.status(), 422);
}

#[tokio::test]
async fn reading_patient_data_leaves_an_audit_row() {
    let app = spawn_app().await;
    let before = app.count("audit_log").await;
    app.get(
        &format!("/api/v1/patients/{}", app.a.patient_id),
        &app.caregiver.token,
    )
    .await;
    app.get(
        &format!("/api/v1/patients/{}/goals", app.a.patient_id),
        &app.caregiver.token,
    )
    .await;
    assert_eq!(app.count("audit_log").await, before + 2);
    let entries: Vec<Value> = app
        .get(
            &format!("/api/v1/audit?patient_id={}", app.a.patient_id),
            &app.admin.token,
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(entries[0]["actor_id"], app.caregiver.user_id.as_str());
    assert_eq!(entries[0]["entity"], "goal");
    assert_eq!(entries[1]["entity"], "patient");
    assert_eq!(entries[1]["action"], "read");
}
