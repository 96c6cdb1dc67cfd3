//! Who may call: the token (a bearer header or the login's HttpOnly cookie) and, for calls that
//! change anything, the origin (no cross-site requests).

use std::path::Path;

use axum::http::{HeaderMap, StatusCode, header};

use super::{ApiError, ConsoleError};

/// The cookie the login sets.
pub const COOKIE: &str = "exoteach_console";
/// The shortest token accepted.
pub const TOKEN_MIN_LEN: usize = 16;

/// The secret every call carries when the gateway has one.
#[derive(Clone, PartialEq, Eq)]
pub struct Token(String);

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(..)")
    }
}

impl Token {
    /// A token of at least [`TOKEN_MIN_LEN`] visible ASCII characters.
    pub fn new(text: &str) -> Result<Token, String> {
        if text.len() < TOKEN_MIN_LEN {
            return Err(format!(
                "the token has {} characters; it needs at least {TOKEN_MIN_LEN}",
                text.len()
            ));
        }
        if !text.bytes().all(|b| b.is_ascii_graphic()) {
            return Err("the token may hold only visible ASCII characters (no spaces)".into());
        }
        Ok(Token(text.to_owned()))
    }

    /// The token in `file` (its first line, without surrounding white space).
    pub fn read(file: &Path) -> Result<Token, ConsoleError> {
        let error = |rule: String| ConsoleError::TokenFile {
            file: file.to_path_buf(),
            rule,
        };
        let text = std::fs::read_to_string(file).map_err(|e| error(format!("cannot read: {e}")))?;
        Token::new(text.lines().next().unwrap_or("").trim()).map_err(error)
    }

    /// Whether `candidate` is the token, in a time that does not depend on where they differ.
    pub fn matches(&self, candidate: &str) -> bool {
        let (a, b) = (self.0.as_bytes(), candidate.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }

    /// The login's `Set-Cookie` value.
    pub fn cookie(&self) -> String {
        format!("{COOKIE}={}; HttpOnly; SameSite=Strict; Path=/", self.0)
    }
}

/// The token a request carries: `Authorization: Bearer ..` or the login's cookie.
fn presented(headers: &HeaderMap) -> Option<&str> {
    let bearer = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "));
    bearer.or_else(|| {
        headers
            .get_all(header::COOKIE)
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(';'))
            .find_map(|pair| pair.trim().strip_prefix(COOKIE)?.strip_prefix('='))
    })
}

/// 401 unless the request carries `token` (always fine without one).
pub fn check_token(token: Option<&Token>, headers: &HeaderMap) -> Result<(), ApiError> {
    let Some(token) = token else { return Ok(()) };
    match presented(headers) {
        Some(candidate) if token.matches(candidate) => Ok(()),
        Some(_) => Err(ApiError::new(
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "wrong token",
        )),
        None => Err(ApiError::new(
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "this console needs its token: log in, or send Authorization: Bearer TOKEN",
        )),
    }
}

/// 403 for a cross-site request: an `Origin` other than the page's own (`http(s)://<Host>`), or,
/// without `Origin`, a browser's `Sec-Fetch-Site` other than `same-origin` or `none`.
pub fn check_origin(headers: &HeaderMap) -> Result<(), ApiError> {
    let text = |name| headers.get(name).and_then(|v| v.to_str().ok());
    let forbidden = |why: String| Err(ApiError::new(StatusCode::FORBIDDEN, "cross_origin", why));
    if let Some(origin) = headers.get(header::ORIGIN) {
        let host = text(header::HOST).unwrap_or("");
        let origin = origin.to_str().unwrap_or("");
        let own = ["http://", "https://"]
            .iter()
            .any(|scheme| origin.strip_prefix(scheme) == Some(host) && !host.is_empty());
        if !own {
            return forbidden(format!(
                "a request from origin {origin:?} may not change anything on the console of {host:?}"
            ));
        }
        return Ok(());
    }
    match text(header::HeaderName::from_static("sec-fetch-site")) {
        None | Some("same-origin") | Some("none") => Ok(()),
        Some(site) => forbidden(format!(
            "a {site} request may not change anything on the console"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    fn headers(pairs: &[(&'static str, &str)]) -> HeaderMap {
        let mut map = HeaderMap::new();
        for (name, value) in pairs {
            map.append(*name, HeaderValue::from_str(value).unwrap());
        }
        map
    }

    #[test]
    fn a_token_is_long_visible_ascii_and_matches_only_itself() {
        assert!(Token::new("short").unwrap_err().contains("at least 16"));
        assert!(
            Token::new("with a space in it!")
                .unwrap_err()
                .contains("visible ASCII")
        );
        let token = Token::new("0123456789abcdef").unwrap();
        assert!(token.matches("0123456789abcdef"));
        for other in [
            "0123456789abcdeF",
            "0123456789abcde",
            "0123456789abcdef0",
            "",
        ] {
            assert!(!token.matches(other), "{other}");
        }
        assert_eq!(format!("{token:?}"), "Token(..)");
    }

    #[test]
    fn the_token_comes_by_bearer_header_or_cookie_and_nothing_else() {
        let token = Token::new("0123456789abcdef").unwrap();
        let ok = |pairs: &[(&'static str, &str)]| check_token(Some(&token), &headers(pairs));
        assert_eq!(ok(&[("authorization", "Bearer 0123456789abcdef")]), Ok(()));
        assert_eq!(
            ok(&[("cookie", "a=b; exoteach_console=0123456789abcdef")]),
            Ok(())
        );
        for bad in [
            vec![],
            vec![("authorization", "Bearer 0123456789abcdeX")],
            vec![("authorization", "Basic 0123456789abcdef")],
            vec![("cookie", "exoteach_consolex=0123456789abcdef")],
            vec![("cookie", "exoteach_console=nope")],
        ] {
            let error = ok(&bad).expect_err("refused");
            assert_eq!(error.status, StatusCode::UNAUTHORIZED, "{bad:?}");
        }
        // Without a token (loopback), anyone on the machine may call.
        assert_eq!(check_token(None, &HeaderMap::new()), Ok(()));
    }

    #[test]
    fn only_the_pages_own_origin_may_change_anything() {
        let host = ("host", "127.0.0.1:8090");
        assert_eq!(
            check_origin(&headers(&[host, ("origin", "http://127.0.0.1:8090")])),
            Ok(())
        );
        assert_eq!(check_origin(&headers(&[host])), Ok(()));
        assert_eq!(
            check_origin(&headers(&[host, ("sec-fetch-site", "same-origin")])),
            Ok(())
        );
        for bad in [
            vec![host, ("origin", "http://evil.example")],
            vec![host, ("origin", "http://127.0.0.1:8091")],
            vec![host, ("origin", "null")],
            vec![("origin", "http://")],
            vec![host, ("sec-fetch-site", "cross-site")],
            vec![host, ("sec-fetch-site", "same-site")],
        ] {
            let error = check_origin(&headers(&bad)).expect_err("refused");
            assert_eq!(error.status, StatusCode::FORBIDDEN, "{bad:?}");
            assert_eq!(error.code, "cross_origin");
        }
    }
}
