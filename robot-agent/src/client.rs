//! The HTTP client for the robot endpoints of `/api/v1` (SPEC §5).
//!
//! Every failure is sorted into what the caller must do about it: retry later (transport errors,
//! 5xx, 429, honouring `Retry-After`), stop (the token was refused) or give up on this one request
//! (any other 4xx: retrying the same bytes cannot succeed).
use std::time::Duration;

use protocol::{ErrorBody, Heartbeat, Plan, SessionLog, SessionReceipt};
use reqwest::StatusCode;
use reqwest::blocking::{Client as Http, RequestBuilder, Response};
use reqwest::header::{AUTHORIZATION, ETAG, HeaderMap, IF_NONE_MATCH, RETRY_AFTER};
use time::OffsetDateTime;

pub use reqwest::Url;

use crate::error::AgentError;

/// What went wrong with a request, by what to do about it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HttpError {
    /// The server could not be reached or did not answer in time: retry later.
    #[error("server unreachable: {0}")]
    Transport(String),
    /// The token was refused (401/403): retrying will not help.
    #[error("token refused (HTTP {status}): {message}")]
    Unauthorized {
        /// 401 or 403.
        status: u16,
        /// The server's explanation.
        message: String,
    },
    /// 429 or 5xx: retry later, not before `retry_after` if the server said so.
    #[error("server busy or failing (HTTP {status})")]
    Unavailable {
        /// The status.
        status: u16,
        /// The server's `Retry-After`, if any.
        retry_after: Option<Duration>,
    },
    /// Any other 4xx: this request will never succeed as it is.
    #[error("request refused (HTTP {status}): {body}")]
    Refused {
        /// The status.
        status: u16,
        /// The error body (an `ErrorBody` when the server follows the contract).
        body: serde_json::Value,
    },
    /// A 2xx whose body does not parse.
    #[error("unexpected answer: {0}")]
    Protocol(String),
}

impl HttpError {
    /// Whether the request may succeed if tried again later.
    pub fn is_retryable(&self) -> bool {
        matches!(
            self,
            HttpError::Transport(_) | HttpError::Unavailable { .. } | HttpError::Protocol(_)
        )
    }
}

/// The answer to a plan poll.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanFetch {
    /// 304: the cached plan is current.
    NotModified,
    /// 200: a plan, with its ETag.
    Fresh {
        /// The plan.
        plan: Box<Plan>,
        /// Its ETag.
        etag: Option<String>,
    },
}

/// A client for one server and robot token.
#[derive(Debug, Clone)]
pub struct Client {
    http: Http,
    base: Url,
    auth: String,
}

/// Check a server URL: absolute `http` or `https` with a host. The path (if any) is kept as a
/// prefix for the API.
pub fn parse_server_url(raw: &str) -> Result<Url, AgentError> {
    let bad = |reason: &str| AgentError::BadServerUrl {
        url: raw.to_string(),
        reason: reason.into(),
    };
    let mut url = Url::parse(raw.trim()).map_err(|e| bad(&e.to_string()))?;
    if !matches!(url.scheme(), "http" | "https") {
        return Err(bad("the scheme must be http or https"));
    }
    if url.host_str().is_none_or(str::is_empty) {
        return Err(bad("no host"));
    }
    if url.query().is_some() || url.fragment().is_some() {
        return Err(bad("no query or fragment allowed"));
    }
    if !url.path().ends_with('/') {
        let p = format!("{}/", url.path());
        url.set_path(&p);
    }
    Ok(url)
}

impl Client {
    /// A client for `base` authenticating with `token`.
    pub fn new(base: Url, token: &str, timeout: Duration) -> Result<Self, AgentError> {
        let http = Http::builder()
            .connect_timeout(timeout.min(Duration::from_secs(10)))
            .timeout(timeout)
            .user_agent(concat!("robot-agent/", env!("CARGO_PKG_VERSION")))
            .build()
            .map_err(|e| AgentError::Internal(format!("cannot build the HTTP client: {e}")))?;
        Ok(Client {
            http,
            base,
            auth: format!("Bearer {token}"),
        })
    }

    fn url(&self, path: &str) -> Url {
        self.base
            .join(path)
            .expect("relative API paths always join")
    }

    fn send(&self, req: RequestBuilder) -> Result<Response, HttpError> {
        let resp = req
            .header(AUTHORIZATION, &self.auth)
            .send()
            .map_err(|e| HttpError::Transport(describe(&e)))?;
        let status = resp.status();
        if status.is_success() || status == StatusCode::NOT_MODIFIED {
            return Ok(resp);
        }
        let retry_after = retry_after(resp.headers(), OffsetDateTime::now_utc());
        let text = resp.text().unwrap_or_default();
        let body = serde_json::from_str::<serde_json::Value>(&text)
            .unwrap_or_else(|_| serde_json::Value::String(text.chars().take(500).collect()));
        let code = status.as_u16();
        Err(match status {
            StatusCode::UNAUTHORIZED | StatusCode::FORBIDDEN => HttpError::Unauthorized {
                status: code,
                message: serde_json::from_value::<ErrorBody>(body.clone())
                    .map(|b| b.message)
                    .unwrap_or_else(|_| body.to_string()),
            },
            StatusCode::TOO_MANY_REQUESTS | StatusCode::REQUEST_TIMEOUT => HttpError::Unavailable {
                status: code,
                retry_after,
            },
            s if s.is_server_error() => HttpError::Unavailable {
                status: code,
                retry_after,
            },
            _ => HttpError::Refused { status: code, body },
        })
    }

    /// `GET /api/v1/robot/plan`, conditional on `etag`.
    pub fn get_plan(&self, etag: Option<&str>) -> Result<PlanFetch, HttpError> {
        let mut req = self.http.get(self.url("api/v1/robot/plan"));
        if let Some(tag) = etag {
            req = req.header(IF_NONE_MATCH, tag);
        }
        let resp = self.send(req)?;
        if resp.status() == StatusCode::NOT_MODIFIED {
            return Ok(PlanFetch::NotModified);
        }
        let etag = resp
            .headers()
            .get(ETAG)
            .and_then(|v| v.to_str().ok())
            .map(str::to_string);
        let plan: Plan = resp
            .json()
            .map_err(|e| HttpError::Protocol(format!("plan: {e}")))?;
        Ok(PlanFetch::Fresh {
            plan: Box::new(plan),
            etag,
        })
    }

    /// `POST /api/v1/robot/sessions`.
    pub fn post_session(&self, log: &SessionLog) -> Result<SessionReceipt, HttpError> {
        let resp = self.send(self.http.post(self.url("api/v1/robot/sessions")).json(log))?;
        resp.json()
            .map_err(|e| HttpError::Protocol(format!("receipt: {e}")))
    }

    /// `POST /api/v1/robot/heartbeat`.
    pub fn heartbeat(&self, hb: &Heartbeat) -> Result<(), HttpError> {
        self.send(self.http.post(self.url("api/v1/robot/heartbeat")).json(hb))
            .map(drop)
    }
}

/// The error and its causes in one line, without the URL's query (there is none) or the token
/// (never part of an error).
fn describe(e: &reqwest::Error) -> String {
    let mut s = e.to_string();
    let mut src = std::error::Error::source(e);
    while let Some(cause) = src {
        s.push_str(": ");
        s.push_str(&cause.to_string());
        src = cause.source();
    }
    s
}

/// `Retry-After` as a delay: delta-seconds or an HTTP date.
pub fn retry_after(headers: &HeaderMap, now: OffsetDateTime) -> Option<Duration> {
    let v = headers.get(RETRY_AFTER)?.to_str().ok()?.trim();
    if let Ok(secs) = v.parse::<u64>() {
        return Some(Duration::from_secs(secs));
    }
    let at = OffsetDateTime::parse(v, &time::format_description::well_known::Rfc2822).ok()?;
    Some(Duration::try_from(at - now).unwrap_or(Duration::ZERO))
}

#[cfg(test)]
mod tests {
    use super::*;
    use reqwest::header::HeaderValue;

    #[test]
    fn server_urls_are_checked_and_get_a_trailing_slash() {
        assert_eq!(
            parse_server_url("http://127.0.0.1:8080").unwrap().as_str(),
            "http://127.0.0.1:8080/"
        );
        assert_eq!(
            parse_server_url("https://care.example/robota")
                .unwrap()
                .as_str(),
            "https://care.example/robota/"
        );
        for bad in [
            "127.0.0.1:8080",
            "ftp://x",
            "http://",
            "not a url",
            "http://h/?a=1",
        ] {
            let e = parse_server_url(bad).unwrap_err();
            assert_eq!(e.exit(), crate::error::Exit::BadServerUrl, "{bad}");
        }
    }

    #[test]
    fn api_paths_join_under_a_prefix() {
        let c = Client::new(
            parse_server_url("http://h:1/robota").unwrap(),
            "t",
            Duration::from_secs(1),
        )
        .unwrap();
        assert_eq!(
            c.url("api/v1/robot/plan").as_str(),
            "http://h:1/robota/api/v1/robot/plan"
        );
    }

    #[test]
    fn retry_after_reads_seconds_and_http_dates() {
        let mut h = HeaderMap::new();
        h.insert(RETRY_AFTER, HeaderValue::from_static("120"));
        assert_eq!(
            retry_after(&h, OffsetDateTime::now_utc()),
            Some(Duration::from_secs(120))
        );
        h.insert(
            RETRY_AFTER,
            HeaderValue::from_static("Sun, 06 Nov 1994 08:49:37 GMT"),
        );
        let now = time::macros::datetime!(1994-11-06 08:48:37 UTC);
        assert_eq!(retry_after(&h, now), Some(Duration::from_secs(60)));
        h.insert(RETRY_AFTER, HeaderValue::from_static("soon"));
        assert_eq!(retry_after(&h, now), None);
    }

    #[test]
    fn an_unreachable_server_is_a_retryable_transport_error() {
        // Port 9 on loopback: nothing listens there in a test sandbox, so the connect is refused.
        let c = Client::new(
            parse_server_url("http://127.0.0.1:9").unwrap(),
            "t",
            Duration::from_secs(2),
        )
        .unwrap();
        let e = c.get_plan(None).unwrap_err();
        assert!(matches!(e, HttpError::Transport(_)), "{e:?}");
        assert!(e.is_retryable());
    }
}
