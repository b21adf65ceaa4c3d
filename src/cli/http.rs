//! The HTTP client of `groundnav healthcheck` and `groundnav loadtest`: hyper's HTTP/1.1
//! client connection (`hyper::client::conn::http1`) on a tokio `TcpStream`, one keep-alive
//! connection per caller. What is written here is only what hyper leaves to its user: parsing
//! the `http://` URL into a host to resolve and connect to, and connecting.

use bytes::Bytes;
use http_body_util::{BodyExt, Full};
use hyper::client::conn::http1::SendRequest;
use hyper::{Method, Request, Uri};
use hyper_util::rt::TokioIo;
use std::net::SocketAddr;
use tokio::net::TcpStream;

/// Why a URL or an exchange failed.
#[derive(Debug, thiserror::Error)]
pub enum HttpError {
    /// The URL is not one this client can use.
    #[error("bad URL {url:?}: {reason}")]
    BadUrl {
        /// The URL as given.
        url: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The host name did not resolve to any address.
    #[error("cannot resolve {0}")]
    Resolve(String),
    /// Connecting failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The answer is not HTTP/1.x as hyper reads it.
    #[error("malformed response: {0}")]
    Malformed(hyper::Error),
    /// The exchange failed otherwise (hyper's error: the connection closed early, ...).
    #[error("{0}")]
    Http(hyper::Error),
    /// The request could not be built (a header value that is not valid).
    #[error("bad request: {0}")]
    Request(#[from] hyper::http::Error),
}

impl From<hyper::Error> for HttpError {
    fn from(e: hyper::Error) -> Self {
        if e.is_parse() {
            HttpError::Malformed(e)
        } else {
            HttpError::Http(e)
        }
    }
}

impl HttpError {
    /// A short name of the failure for reports: `refused`, `reset`, `io`, `closed`,
    /// `malformed`, `resolve` or `request`.
    pub fn kind(&self) -> &'static str {
        use std::io::ErrorKind;
        match self {
            HttpError::Io(io) if io.kind() == ErrorKind::ConnectionRefused => "refused",
            HttpError::Io(io)
                if matches!(
                    io.kind(),
                    ErrorKind::ConnectionReset | ErrorKind::BrokenPipe
                ) =>
            {
                "reset"
            }
            HttpError::Io(_) => "io",
            HttpError::Malformed(_) => "malformed",
            HttpError::Http(e) if e.is_incomplete_message() || e.is_closed() || e.is_canceled() => {
                "closed"
            }
            HttpError::Http(_) => "io",
            HttpError::BadUrl { .. } | HttpError::Resolve(_) => "resolve",
            HttpError::Request(_) => "request",
        }
    }
}

/// Where requests go: a parsed `http://host[:port]/path?query` URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Target {
    /// Host name or IP literal (IPv6 without brackets).
    pub host: String,
    /// TCP port (80 when the URL names none).
    pub port: u16,
    /// Path and query sent in the request line, starting with `/`.
    pub path: String,
    /// The `Host` header: the URL's authority as written.
    pub authority: String,
}

impl Target {
    /// Parses an `http://` URL (with `http::Uri`); `https://`, user info and fragments are
    /// refused with a reason.
    pub fn parse(url: &str) -> Result<Self, HttpError> {
        let bad = |reason: &str| HttpError::BadUrl {
            url: url.to_string(),
            reason: reason.to_string(),
        };
        if url.contains('#') {
            return Err(bad("a fragment (#...) is never sent to a server"));
        }
        let uri: Uri = url.parse().map_err(|e| bad(&format!("{e}")))?;
        match uri.scheme_str().map(str::to_ascii_lowercase).as_deref() {
            Some("http") => {}
            Some("https") => {
                return Err(bad(
                    "https is not supported: TLS ends at the ingress or reverse proxy; use the plain http:// address of the server",
                ));
            }
            _ => return Err(bad("it must start with http://")),
        }
        let authority = uri.authority().ok_or_else(|| bad("it names no host"))?;
        if authority.as_str().contains('@') {
            return Err(bad("user info in the URL is not supported"));
        }
        let host = authority
            .host()
            .trim_start_matches('[')
            .trim_end_matches(']');
        if host.is_empty() {
            return Err(bad("it names no host"));
        }
        // The port as written (after an IPv6 literal's `]`): `Authority::port` hides one that
        // does not fit 16 bits.
        let written = authority.as_str();
        let after_host = &written[written.rfind(']').map_or(0, |i| i + 1)..];
        let port = match after_host.rsplit_once(':') {
            None => 80,
            Some((_, p)) => match p.parse::<u16>() {
                Ok(p) if p > 0 => p,
                _ => return Err(bad("the port must be a number from 1 to 65535")),
            },
        };
        let path = uri
            .path_and_query()
            .map_or("/".to_string(), |p| match p.as_str() {
                q if q.starts_with('?') => format!("/{q}"),
                "" => "/".to_string(),
                s => s.to_string(),
            });
        Ok(Self {
            host: host.to_string(),
            port,
            path,
            authority: authority.as_str().to_string(),
        })
    }

    /// The socket addresses the host resolves to.
    pub async fn resolve(&self) -> Result<Vec<SocketAddr>, HttpError> {
        let addrs: Vec<SocketAddr> = tokio::net::lookup_host((self.host.as_str(), self.port))
            .await
            .map_err(|e| HttpError::Resolve(format!("{}: {e}", self.host)))?
            .collect();
        if addrs.is_empty() {
            return Err(HttpError::Resolve(self.host.clone()));
        }
        Ok(addrs)
    }
}

/// A request to send again and again: method, target, headers and body.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The method.
    pub method: Method,
    /// Where it goes.
    pub target: Target,
    /// Headers, name and value, sent as given (plus `Host`).
    pub headers: Vec<(String, String)>,
    /// The body (sent with a `Content-Length`).
    pub body: Bytes,
}

/// An answer: its status, reason phrase, body and whether the server will close the
/// connection.
#[derive(Debug, Clone)]
pub struct Answer {
    /// The status code.
    pub status: u16,
    /// The canonical reason phrase of the status.
    pub reason: &'static str,
    /// The body.
    pub body: Bytes,
}

/// One keep-alive HTTP/1.1 connection (hyper's client connection).
#[derive(Debug)]
pub struct Connection {
    sender: SendRequest<Full<Bytes>>,
}

impl Connection {
    /// Connects to the first of `addrs` that accepts and starts hyper's connection task.
    pub async fn connect(addrs: &[SocketAddr]) -> Result<Self, HttpError> {
        let mut last = None;
        for addr in addrs {
            match TcpStream::connect(addr).await {
                Ok(stream) => {
                    let _ = stream.set_nodelay(true);
                    let (sender, conn) =
                        hyper::client::conn::http1::handshake(TokioIo::new(stream)).await?;
                    tokio::spawn(async move {
                        let _ = conn.await;
                    });
                    return Ok(Self { sender });
                }
                Err(e) => {
                    last = Some(std::io::Error::new(
                        e.kind(),
                        format!("cannot connect to {addr}: {e}"),
                    ))
                }
            }
        }
        Err(HttpError::Io(last.unwrap_or_else(|| {
            std::io::Error::new(std::io::ErrorKind::NotFound, "no address to connect to")
        })))
    }

    /// Whether the connection can take another request (false once the server closed it).
    pub fn is_open(&self) -> bool {
        !self.sender.is_closed()
    }

    /// Sends `req` and reads the whole answer.
    pub async fn send(&mut self, req: &Prepared) -> Result<Answer, HttpError> {
        self.sender.ready().await?;
        let mut builder = Request::builder()
            .method(req.method.clone())
            .uri(req.target.path.as_str())
            .header(hyper::header::HOST, req.target.authority.as_str());
        for (name, value) in &req.headers {
            builder = builder.header(name.as_str(), value.as_str());
        }
        let request = builder.body(Full::new(req.body.clone()))?;
        let response = self.sender.send_request(request).await?;
        let status = response.status();
        let body = response.into_body().collect().await?.to_bytes();
        Ok(Answer {
            status: status.as_u16(),
            reason: status.canonical_reason().unwrap_or(""),
            body,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(url: &str) -> Target {
        Target::parse(url).unwrap()
    }

    #[test]
    fn urls_parse_into_host_port_and_path() {
        let t = parse("http://127.0.0.1:8080/v1/segment?overlay=1");
        assert_eq!(t.host, "127.0.0.1");
        assert_eq!(t.port, 8080);
        assert_eq!(t.path, "/v1/segment?overlay=1");
        assert_eq!(t.authority, "127.0.0.1:8080");
        let t = parse("http://localhost");
        assert_eq!(
            (t.host.as_str(), t.port, t.path.as_str()),
            ("localhost", 80, "/")
        );
        let t = parse("http://[::1]:9000/?x=1");
        assert_eq!(
            (t.host.as_str(), t.port, t.path.as_str()),
            ("::1", 9000, "/?x=1")
        );
    }

    #[test]
    fn urls_this_client_cannot_use_are_refused_with_a_reason() {
        for (url, reason) in [
            ("https://127.0.0.1/", "https is not supported"),
            ("ftp://127.0.0.1/", "must start with http://"),
            ("127.0.0.1:8080", "must start with http://"),
            ("http://user@127.0.0.1/", "user info"),
            ("http://127.0.0.1/#x", "fragment"),
            ("http://127.0.0.1:0/", "port must be"),
            ("http://127.0.0.1:99999/", "port must be"),
            ("http://:8080/", "bad URL"),
        ] {
            let e = Target::parse(url).unwrap_err().to_string();
            assert!(e.contains(reason), "{url}: {e}");
        }
    }
}
