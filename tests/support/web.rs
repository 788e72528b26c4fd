//! The browser path without a browser: a client that keeps cookies, the CSRF token of a page's
//! form, and signing in through the login form.
use reqwest::{Client, Response};

/// A client that keeps cookies and does not follow redirects, as one browser session.
pub fn cookie_client() -> Client {
    Client::builder()
        .cookie_store(true)
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .expect("cookie client")
}

/// The value of the first hidden `csrf` field in a page, if it has one.
pub fn find_csrf(html: &str) -> Option<String> {
    let key = "name=\"csrf\" value=\"";
    let at = html.find(key)? + key.len();
    html[at..].split('"').next().map(str::to_string)
}

/// The value of the hidden `csrf` field of a page with a form.
pub fn hidden_csrf(html: &str) -> String {
    find_csrf(html).expect("csrf field")
}

/// Submits the login form of the server at `base` as a browser would: fetches `/login` (whose
/// login CSRF cookie `client` keeps) and posts the credentials with the form's token. Returns
/// that token and the answer.
pub async fn submit_login(
    client: &Client,
    base: &str,
    username: &str,
    password: &str,
) -> (String, Response) {
    let page = client
        .get(format!("{base}/login"))
        .send()
        .await
        .expect("GET /login");
    assert_eq!(page.status(), 200, "the login page");
    let csrf = hidden_csrf(&page.text().await.expect("login page"));
    let r = client
        .post(format!("{base}/login"))
        .form(&[
            ("username", username),
            ("password", password),
            ("csrf", &csrf),
        ])
        .send()
        .await
        .expect("POST /login");
    (csrf, r)
}

/// A cookie client signed in through the login form as `username` (asserts the sign-in worked).
pub async fn signed_in(base: &str, username: &str, password: &str) -> Client {
    let client = cookie_client();
    let (_, r) = submit_login(&client, base, username, password).await;
    assert_eq!(r.status(), 303, "{username} signs in");
    client
}
