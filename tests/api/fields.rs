//! Text fields every store shares rules for: IANA time zones the bundled database knows, no NUL
//! bytes anywhere, media links that are `https://` or a path on this site.
use robota_e2e::{assert_error, spawn_app};
use serde_json::json;

#[tokio::test]
async fn an_unknown_iana_time_zone_is_refused() {
    let app = spawn_app().await;
    for zone in ["Mars/Olympus_Mons", "Amsterdam", "Europe/Atlantis"] {
        let r = app
            .post(
                "/api/v1/patients",
                &app.therapist.token,
                &json!({ "display_name": "X", "timezone": zone }),
            )
            .await;
        assert_error(r, 422, "timezone").await;
        let r = app
            .patch(
                &format!("/api/v1/patients/{}", app.a.patient_id),
                &app.therapist.token,
                &json!({ "timezone": zone }),
            )
            .await;
        assert_error(r, 422, "timezone").await;
    }
    let r = app
        .post(
            "/api/v1/patients",
            &app.therapist.token,
            &json!({ "display_name": "X", "timezone": "Europe/Amsterdam" }),
        )
        .await;
    assert_eq!(r.status(), 201);
}

#[tokio::test]
async fn nul_bytes_are_refused_in_every_stored_text() {
    let app = spawn_app().await;
    let nul = "bad\u{0}text";
    let patient = format!("/api/v1/patients/{}", app.a.patient_id);
    let goals = format!("{patient}/goals");
    let goal = format!("{goals}/{}", app.a.goal_id);
    let cases = [
        (
            "/api/v1/patients",
            &app.therapist.token,
            json!({ "display_name": nul }),
            "display_name",
            false,
        ),
        (
            "/api/v1/patients",
            &app.therapist.token,
            json!({ "display_name": "X", "notes": nul }),
            "notes",
            false,
        ),
        (
            patient.as_str(),
            &app.therapist.token,
            json!({ "notes": nul }),
            "notes",
            true,
        ),
        (
            goals.as_str(),
            &app.therapist.token,
            json!({ "advice_set": "pelvic_tilt", "advice_text": nul }),
            "advice_text",
            false,
        ),
        (
            goal.as_str(),
            &app.therapist.token,
            json!({ "advice_text": nul }),
            "advice_text",
            true,
        ),
        (
            "/api/v1/advice-sets",
            &app.therapist.token,
            json!({ "key": "nul_set", "title": nul, "advice_text": "Stretch", "target_groups": ["back"] }),
            "title",
            false,
        ),
        (
            "/api/v1/advice-sets",
            &app.therapist.token,
            json!({ "key": "nul_set", "title": "T", "advice_text": nul, "target_groups": ["back"] }),
            "advice_text",
            false,
        ),
        (
            "/api/v1/catalogues/prehab-rsi/options",
            &app.admin.token,
            json!({ "id": "back.standing", "group": "back", "variant": "standing", "title": nul, "instructions": "Stand" }),
            "title",
            false,
        ),
        (
            "/api/v1/catalogues/prehab-rsi/options",
            &app.admin.token,
            json!({ "id": "back.standing", "group": "back", "variant": "standing", "title": "T", "instructions": nul }),
            "instructions",
            false,
        ),
        (
            &format!("{patient}/robots"),
            &app.admin.token,
            json!({ "name": nul }),
            "name",
            false,
        ),
        (
            "/api/v1/users",
            &app.admin.token,
            json!({ "username": "nul.user", "role": "caregiver", "display_name": nul }),
            "display_name",
            false,
        ),
        (
            &format!("/api/v1/users/{}", app.caregiver.user_id),
            &app.admin.token,
            json!({ "display_name": nul }),
            "display_name",
            true,
        ),
        (
            "/api/v1/tokens",
            &app.caregiver.token,
            json!({ "name": nul }),
            "name",
            false,
        ),
    ];
    for (path, token, body, field, patch) in cases {
        let r = if patch {
            app.patch(path, token, &body).await
        } else {
            app.post(path, token, &body).await
        };
        assert_error(r, 422, field).await;
    }
    let r = app
        .post(
            "/api/v1/robot/heartbeat",
            &app.a.robot.token,
            &json!({ "agent_version": nul, "plan_version": 0, "queued_sessions": 0 }),
        )
        .await;
    assert_eq!(r.status(), 422, "{}", r.text().await.unwrap());
}

#[tokio::test]
async fn media_links_are_https_or_site_relative_only() {
    let app = spawn_app().await;
    let option = |id: &str, media: &str| {
        let (group, variant) = id.split_once('.').unwrap();
        json!({ "id": id, "group": group, "variant": variant, "title": "T",
                "instructions": "Do it slowly.", "media_url": media })
    };
    for bad in [
        "//evil.example/v.mp4",
        "http://media.example/v.mp4",
        "javascript:alert(1)",
        "data:video/mp4;base64,AAAA",
        "media/x.mp4",
    ] {
        let r = app
            .post(
                "/api/v1/catalogues/prehab-rsi/options",
                &app.admin.token,
                &option("back.standing", bad),
            )
            .await;
        assert_error(r, 422, "media_url").await;
    }
    // Both accepted shapes pass the link check (the id then clashes with the built-in option).
    for good in ["https://media.example/v.mp4", "/media/x.mp4"] {
        let r = app
            .post(
                "/api/v1/catalogues/prehab-rsi/options",
                &app.admin.token,
                &option("back.standing", good),
            )
            .await;
        assert_error(r, 409, "id").await;
    }
}

/// Text that is only looked up, never stored, may hold a NUL too: SQLite finds nothing, and
/// PostgreSQL (whose text cannot hold one) must answer the same, not fail the request.
#[tokio::test]
async fn a_nul_byte_in_looked_up_text_finds_nothing_on_either_backend() {
    let app = spawn_app().await;
    let r = app
        .client
        .post(app.url("/api/v1/auth/login"))
        .json(&json!({ "username": "admin\u{0}", "password": "x" }))
        .send()
        .await
        .unwrap();
    assert_error(r, 401, None).await;
    let r = app
        .get(
            "/api/v1/catalogues/prehab%00rsi/options",
            &app.therapist.token,
        )
        .await;
    assert_error(r, 404, None).await;
    let r = app
        .get("/api/v1/advice-sets/pelvic%00tilt", &app.therapist.token)
        .await;
    assert_error(r, 404, None).await;
    let r = app
        .get("/api/v1/audit?action=upload%00", &app.admin.token)
        .await;
    assert!(r.status().is_client_error(), "{}", r.status());
    let r = app.get("/api/v1/health", "").await;
    assert_eq!(r.status(), 200);
}
