//! Who may talk to the studio.
//!
//! A server on loopback is still reachable from every web page the user opens: a hostile page
//! can send requests to `127.0.0.1:8350`, and through DNS rebinding even read the answers (its
//! own host name suddenly resolves to 127.0.0.1, so the browser calls it same-origin). The
//! guard therefore
//!
//! * accepts a request only when its `Host` header names the bound address (or `localhost`
//!   with the bound port), which a rebinding page cannot fake;
//! * accepts a WebSocket upgrade only when its `Origin` is the studio's own origin (browsers
//!   do not apply the same-origin policy to WebSockets);
//! * when exposed with `--listen`, asks for the random access token (in the URL query
//!   `?token=` or the `fringe_token` cookie, `SameSite=Strict`, set on the first visit). The
//!   machine is then reached under names the studio cannot know, so the `Host` may be any, and
//!   a WebSocket's `Origin` must be the page's own (`http://` + that request's `Host`); a
//!   rebinding page has neither the token nor the cookie.

use std::net::SocketAddr;

/// The policy of one running server.
#[derive(Debug, Clone)]
pub struct Guard {
    /// Host header values accepted (e.g. `127.0.0.1:8350`, `localhost:8350`).
    hosts: Vec<String>,
    /// Access token required in addition, when exposed.
    token: Option<String>,
}

/// Why a request was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Refusal {
    /// The `Host` header is missing or names another host.
    #[error("refused: Host '{0}' is not this studio's address")]
    Host(String),
    /// A WebSocket upgrade from another origin (or none).
    #[error("refused: WebSocket from origin '{0}' (only the studio's own page may connect)")]
    Origin(String),
    /// The access token is missing or wrong.
    #[error("refused: missing or wrong access token")]
    Token,
}

impl Guard {
    /// The policy for a server bound to `addr`, with `token` required when `Some`.
    pub fn new(addr: SocketAddr, token: Option<String>) -> Self {
        let port = addr.port();
        let mut hosts = vec![format!("{}:{port}", host_literal(addr))];
        if addr.ip().is_loopback() {
            hosts.push(format!("localhost:{port}"));
        }
        Self { hosts, token }
    }

    /// The page URL (with the token when one is required).
    pub fn url(&self) -> String {
        match &self.token {
            Some(t) => format!("http://{}/?token={t}", self.hosts[0]),
            None => format!("http://{}/", self.hosts[0]),
        }
    }

    /// The access token, when one is required.
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }

    /// Checks the `Host` header. When exposed (a token is required) the machine may be reached
    /// under any of its names, so any non-empty host passes here and the token decides.
    pub fn check_host(&self, host: Option<&str>) -> Result<(), Refusal> {
        let host = host.unwrap_or("").trim().to_ascii_lowercase();
        let ok = if self.token.is_some() { !host.is_empty() } else { self.hosts.contains(&host) };
        if ok { Ok(()) } else { Err(Refusal::Host(host)) }
    }

    /// Checks the `Origin` of a WebSocket upgrade whose `Host` header is `host`: exactly
    /// `http://` + an accepted host (exposed: `http://` + the request's own host).
    pub fn check_origin(&self, origin: Option<&str>, host: Option<&str>) -> Result<(), Refusal> {
        let origin = origin.unwrap_or("").trim().to_ascii_lowercase();
        let host = host.unwrap_or("").trim().to_ascii_lowercase();
        let ok = origin.strip_prefix("http://").is_some_and(|rest| {
            if self.token.is_some() {
                !rest.is_empty() && rest == host
            } else {
                self.hosts.iter().any(|h| *h == rest)
            }
        });
        if ok { Ok(()) } else { Err(Refusal::Origin(origin)) }
    }

    /// Checks the access token from the query string and the cookie header.
    pub fn check_token(&self, query: Option<&str>, cookie: Option<&str>) -> Result<(), Refusal> {
        let Some(want) = &self.token else { return Ok(()) };
        let from_query = query
            .unwrap_or("")
            .split('&')
            .filter_map(|kv| kv.strip_prefix("token="))
            .any(|v| constant_time_eq(v, want));
        let from_cookie = cookie
            .unwrap_or("")
            .split(';')
            .filter_map(|kv| kv.trim().strip_prefix("fringe_token="))
            .any(|v| constant_time_eq(v, want));
        if from_query || from_cookie { Ok(()) } else { Err(Refusal::Token) }
    }
}

/// `addr`'s IP as it appears in a Host header (`[::1]` for IPv6).
fn host_literal(addr: SocketAddr) -> String {
    match addr {
        SocketAddr::V4(a) => a.ip().to_string(),
        SocketAddr::V6(a) => format!("[{}]", a.ip()),
    }
}

/// Compares two strings without an early exit on the first difference.
fn constant_time_eq(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// A random 128-bit access token, hex.
pub fn random_token() -> String {
    let bytes: [u8; 16] = rand::random();
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn host_and_origin_rules() {
        let g = Guard::new("127.0.0.1:8350".parse().unwrap(), None);
        assert!(g.check_host(Some("127.0.0.1:8350")).is_ok());
        assert!(g.check_host(Some("LOCALHOST:8350")).is_ok());
        assert!(g.check_host(Some("evil.example:8350")).is_err());
        assert!(g.check_host(Some("127.0.0.1:8351")).is_err());
        assert!(g.check_host(None).is_err());
        let h = Some("127.0.0.1:8350");
        assert!(g.check_origin(Some("http://127.0.0.1:8350"), h).is_ok());
        assert!(g.check_origin(Some("http://evil.example"), h).is_err());
        assert!(g.check_origin(Some("http://evil.example"), Some("evil.example")).is_err());
        assert!(g.check_origin(Some("null"), h).is_err());
        assert!(g.check_origin(None, h).is_err());
    }

    #[test]
    fn token_from_query_or_cookie() {
        let g = Guard::new("0.0.0.0:9000".parse().unwrap(), Some("abc123".into()));
        assert!(g.check_token(Some("x=1&token=abc123"), None).is_ok());
        assert!(g.check_token(None, Some("a=b; fringe_token=abc123")).is_ok());
        assert!(g.check_token(Some("token=abc124"), None).is_err());
        assert!(g.check_token(None, None).is_err());
        assert!(g.url().ends_with("/?token=abc123"));
        // Exposed: reached under the machine's own name, the page's origin must match it.
        assert!(g.check_host(Some("scanner.lab:9000")).is_ok());
        assert!(g.check_host(None).is_err());
        let h = Some("scanner.lab:9000");
        assert!(g.check_origin(Some("http://scanner.lab:9000"), h).is_ok());
        assert!(g.check_origin(Some("http://evil.example"), h).is_err());
        assert_eq!(random_token().len(), 32);
    }
}
