//! Shared-token authentication: `authorization: Bearer <token>` on every call.
//!
//! The token is read from a file or an environment variable, never taken as a command-line
//! literal (it would show in `ps` and shell history). The server compares SHA-256 digests of the
//! expected and presented tokens in constant time, so neither the content nor the length of the
//! token leaks through timing.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Arc;

use sha2::{Digest, Sha256};
use tonic::metadata::{AsciiMetadataValue, MetadataValue};
use tonic::service::Interceptor;
use tonic::{Request, Status};

/// Metadata key of the token.
pub const AUTHORIZATION: &str = "authorization";

/// Shortest accepted token.
pub const MIN_TOKEN_LEN: usize = 16;

/// A shared secret. `Debug`/`Display` never show it.
#[derive(Clone, PartialEq, Eq)]
pub struct Token(Arc<str>);

impl fmt::Debug for Token {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Token(<redacted>)")
    }
}

/// Why a token could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum AuthError {
    #[error("reading token file {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("environment variable {0} is not set (or not valid UTF-8)")]
    MissingEnv(String),
    #[error("token from {0} is empty")]
    Empty(String),
    #[error("token from {0} is shorter than {MIN_TOKEN_LEN} characters")]
    TooShort(String),
    #[error("token from {0} has characters other than printable ASCII without spaces")]
    BadCharacters(String),
    #[error("token source {0:?}: expected file:PATH or env:VAR")]
    BadSource(String),
}

impl Token {
    /// A token from a string (surrounding whitespace trimmed): at least [`MIN_TOKEN_LEN`]
    /// printable ASCII characters without spaces (so it fits a header verbatim). `origin` names
    /// where it came from, for errors.
    pub fn new(value: &str, origin: &str) -> Result<Self, AuthError> {
        let v = value.trim();
        if v.is_empty() {
            return Err(AuthError::Empty(origin.into()));
        }
        if !v.bytes().all(|b| b.is_ascii_graphic()) {
            return Err(AuthError::BadCharacters(origin.into()));
        }
        if v.len() < MIN_TOKEN_LEN {
            return Err(AuthError::TooShort(origin.into()));
        }
        Ok(Token(v.into()))
    }

    /// Reads the token from a file (first line; trailing newline ignored). Warns when the file is
    /// readable by group or others.
    pub fn from_file(path: &Path) -> Result<Self, AuthError> {
        let text = std::fs::read_to_string(path).map_err(|source| AuthError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            if let Ok(m) = std::fs::metadata(path) {
                if m.permissions().mode() & 0o077 != 0 {
                    tracing::warn!(path = %path.display(), "token file is readable by group/others (chmod 600)");
                }
            }
        }
        let first = text.lines().next().unwrap_or("");
        Token::new(first, &format!("file {}", path.display()))
    }

    /// Reads the token from an environment variable.
    pub fn from_env(var: &str) -> Result<Self, AuthError> {
        let v = std::env::var(var).map_err(|_| AuthError::MissingEnv(var.into()))?;
        Token::new(&v, &format!("${var}"))
    }

    pub fn load(source: &TokenSource) -> Result<Self, AuthError> {
        match source {
            TokenSource::File(p) => Token::from_file(p),
            TokenSource::Env(v) => Token::from_env(v),
        }
    }

    /// The token itself (for writing a token file; never log it).
    pub fn expose(&self) -> &str {
        &self.0
    }

    /// `Bearer <token>` as a sensitive metadata value (hidden from debug output of headers).
    pub fn bearer(&self) -> AsciiMetadataValue {
        // Token::new admits only visible ASCII, always a valid header value.
        let mut v: AsciiMetadataValue = MetadataValue::try_from(format!("Bearer {}", self.0))
            .unwrap_or_else(|_| MetadataValue::from_static("Bearer -"));
        v.set_sensitive(true);
        v
    }

    fn digest(&self) -> [u8; 32] {
        Sha256::digest(self.0.as_bytes()).into()
    }
}

/// Where to read a token from: `file:PATH` or `env:VAR` (as a CLI flag value, e.g.
/// `--token-from file:/run/secrets/wbc-token`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TokenSource {
    File(PathBuf),
    Env(String),
}

impl FromStr for TokenSource {
    type Err = AuthError;
    fn from_str(s: &str) -> Result<Self, AuthError> {
        if let Some(p) = s.strip_prefix("file:") {
            if !p.is_empty() {
                return Ok(TokenSource::File(PathBuf::from(p)));
            }
        }
        if let Some(v) = s.strip_prefix("env:") {
            if !v.is_empty() {
                return Ok(TokenSource::Env(v.to_string()));
            }
        }
        Err(AuthError::BadSource(s.chars().take(64).collect()))
    }
}

/// Constant-time equality of two digests.
fn ct_eq(a: &[u8; 32], b: &[u8; 32]) -> bool {
    let diff = a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y));
    std::hint::black_box(diff) == 0
}

/// Server interceptor: with a token, every call must carry `authorization: Bearer <token>`;
/// otherwise UNAUTHENTICATED. Without a token (loopback-only servers) every call passes.
#[derive(Clone)]
pub struct AuthInterceptor {
    expected: Option<[u8; 32]>,
}

impl fmt::Debug for AuthInterceptor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("AuthInterceptor")
            .field("enabled", &self.expected.is_some())
            .finish()
    }
}

impl AuthInterceptor {
    pub fn new(token: Option<&Token>) -> Self {
        AuthInterceptor {
            expected: token.map(Token::digest),
        }
    }

    /// Checks a request's metadata.
    pub fn check(&self, metadata: &tonic::metadata::MetadataMap) -> Result<(), Status> {
        let Some(expected) = &self.expected else {
            return Ok(());
        };
        let Some(value) = metadata.get(AUTHORIZATION) else {
            return Err(Status::unauthenticated("missing authorization metadata"));
        };
        let presented = value.as_bytes();
        let token = presented
            .strip_prefix(b"Bearer ")
            .ok_or_else(|| Status::unauthenticated("authorization is not a Bearer token"))?;
        let got: [u8; 32] = Sha256::digest(token).into();
        if ct_eq(expected, &got) {
            Ok(())
        } else {
            Err(Status::unauthenticated("invalid token"))
        }
    }
}

impl Interceptor for AuthInterceptor {
    fn call(&mut self, request: Request<()>) -> Result<Request<()>, Status> {
        self.check(request.metadata())?;
        Ok(request)
    }
}

/// Client interceptor: attaches `authorization: Bearer <token>` to every call (nothing without a
/// token).
#[derive(Clone)]
pub struct ClientAuth {
    header: Option<AsciiMetadataValue>,
}

impl fmt::Debug for ClientAuth {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ClientAuth")
            .field("token", &self.header.is_some())
            .finish()
    }
}

impl ClientAuth {
    pub fn new(token: Option<&Token>) -> Self {
        ClientAuth {
            header: token.map(Token::bearer),
        }
    }
}

impl Interceptor for ClientAuth {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        if let Some(h) = &self.header {
            request.metadata_mut().insert(AUTHORIZATION, h.clone());
        }
        Ok(request)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tonic::metadata::MetadataMap;

    const T: &str = "0123456789abcdef-secret";

    #[test]
    fn token_rules() {
        assert!(Token::new(T, "test").is_ok());
        assert_eq!(Token::new(&format!("  {T}\n"), "test").unwrap().expose(), T);
        assert!(matches!(Token::new("", "t"), Err(AuthError::Empty(_))));
        assert!(matches!(
            Token::new("short", "t"),
            Err(AuthError::TooShort(_))
        ));
        assert!(matches!(
            Token::new("0123456789 abcdefgh", "t"),
            Err(AuthError::BadCharacters(_))
        ));
        assert!(matches!(
            Token::new("0123456789abcdefé", "t"),
            Err(AuthError::BadCharacters(_))
        ));
        assert_eq!(
            format!("{:?}", Token::new(T, "t").unwrap()),
            "Token(<redacted>)"
        );
    }

    #[test]
    fn sources() {
        assert_eq!(
            "file:/x/y".parse::<TokenSource>().unwrap(),
            TokenSource::File("/x/y".into())
        );
        assert_eq!(
            "env:WBC_TOKEN".parse::<TokenSource>().unwrap(),
            TokenSource::Env("WBC_TOKEN".into())
        );
        assert!("0123456789abcdef".parse::<TokenSource>().is_err());
        assert!("file:".parse::<TokenSource>().is_err());
        let dir = std::env::temp_dir().join(format!("wbc-net-token-{}", std::process::id()));
        std::fs::write(&dir, format!("{T}\n")).unwrap();
        assert_eq!(
            Token::load(&TokenSource::File(dir.clone()))
                .unwrap()
                .expose(),
            T
        );
        std::fs::remove_file(&dir).unwrap();
        assert!(matches!(
            Token::load(&TokenSource::File(dir)),
            Err(AuthError::Read { .. })
        ));
        assert!(matches!(
            Token::load(&TokenSource::Env("WBC_NET_TEST_SURELY_UNSET".into())),
            Err(AuthError::MissingEnv(_))
        ));
    }

    #[test]
    fn interceptor() {
        let token = Token::new(T, "t").unwrap();
        let auth = AuthInterceptor::new(Some(&token));
        let mut md = MetadataMap::new();
        assert_eq!(
            auth.check(&md).unwrap_err().code(),
            tonic::Code::Unauthenticated
        );
        md.insert(AUTHORIZATION, token.bearer());
        auth.check(&md).unwrap();
        md.insert(
            AUTHORIZATION,
            MetadataValue::from_static("Bearer 0123456789abcdef-secreT"),
        );
        assert_eq!(
            auth.check(&md).unwrap_err().code(),
            tonic::Code::Unauthenticated
        );
        md.insert(
            AUTHORIZATION,
            MetadataValue::from_static("0123456789abcdef-secret"),
        );
        assert_eq!(
            auth.check(&md).unwrap_err().code(),
            tonic::Code::Unauthenticated
        );
        // No token configured: everything passes.
        AuthInterceptor::new(None)
            .check(&MetadataMap::new())
            .unwrap();
        // The client attaches the header.
        let mut c = ClientAuth::new(Some(&token));
        let req = c.call(Request::new(())).unwrap();
        auth.check(req.metadata()).unwrap();
        assert!(!format!("{:?}", req.metadata()).contains("secret"));
    }
}
