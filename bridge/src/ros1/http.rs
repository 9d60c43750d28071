//! The HTTP/1.x framing under XML-RPC, as xmlrpcpp and Python's xmlrpc speak it (notes §2.3):
//! always `Content-Length: N` (one space after the colon: xmlrpcpp matches it literally),
//! never chunked; header names read case-insensitively; keep-alive honoured on the server.
//!
//! Bounded: the head is at most [`MAX_HEAD`] bytes and a body at most [`MAX_BODY`].

use std::io::{self, BufRead, Write};

/// Longest request/status line plus headers accepted.
pub const MAX_HEAD: usize = 16 * 1024;
/// Largest response body accepted from a master (a `robot_description` URDF is well below).
pub const MAX_BODY: usize = 32 * 1024 * 1024;
/// Largest request body the node's own server accepts: the slave API carries topic names and
/// URI lists only, so a bigger request is hostile and is refused before allocating.
pub const MAX_REQUEST_BODY: usize = 1024 * 1024;

/// Why an HTTP message was rejected.
#[derive(Debug, thiserror::Error)]
pub enum HttpError {
    /// The socket failed or timed out.
    #[error("i/o: {0}")]
    Io(#[from] io::Error),
    /// The peer closed before a message started (normal end of keep-alive).
    #[error("connection closed")]
    Closed,
    /// The head exceeded [`MAX_HEAD`].
    #[error("HTTP head longer than {MAX_HEAD} bytes")]
    HeadTooLong,
    /// No `Content-Length`.
    #[error("no Content-Length header")]
    NoLength,
    /// `Content-Length` over the limit or not a number.
    #[error("bad Content-Length {0:?}")]
    BadLength(String),
    /// The first line is not HTTP.
    #[error("malformed HTTP start line {0:?}")]
    BadStartLine(String),
    /// The response status is not 200.
    #[error("HTTP status {0}")]
    Status(u16),
}

/// A parsed request or response head plus body.
#[derive(Debug)]
pub struct Message {
    /// The start line (request line or status line).
    pub start_line: String,
    /// Whether the connection stays open after this message.
    pub keep_alive: bool,
    /// The body.
    pub body: Vec<u8>,
}

fn read_line_bounded(r: &mut impl BufRead, budget: &mut usize) -> Result<String, HttpError> {
    let mut line = Vec::new();
    loop {
        let buf = r.fill_buf()?;
        if buf.is_empty() {
            return if line.is_empty() {
                Err(HttpError::Closed)
            } else {
                Err(io::Error::from(io::ErrorKind::UnexpectedEof).into())
            };
        }
        let (take, done) = match buf.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (buf.len(), false),
        };
        if take > *budget {
            return Err(HttpError::HeadTooLong);
        }
        *budget -= take;
        line.extend_from_slice(&buf[..take]);
        r.consume(take);
        if done {
            let text = String::from_utf8_lossy(&line);
            return Ok(text.trim_end_matches(['\r', '\n']).to_string());
        }
    }
}

/// Reads one HTTP message (request or response) with a `Content-Length` body of at most
/// [`MAX_BODY`] bytes.
pub fn read_message(r: &mut impl BufRead) -> Result<Message, HttpError> {
    read_message_limited(r, MAX_BODY)
}

/// Reads one HTTP message whose body is at most `max_body` bytes.
pub fn read_message_limited(r: &mut impl BufRead, max_body: usize) -> Result<Message, HttpError> {
    let mut budget = MAX_HEAD;
    let mut start_line = read_line_bounded(r, &mut budget)?;
    while start_line.is_empty() {
        start_line = read_line_bounded(r, &mut budget)?;
    }
    let version_1_0 = start_line.starts_with("HTTP/1.0") || start_line.ends_with("HTTP/1.0");
    if !start_line.contains("HTTP/") {
        return Err(HttpError::BadStartLine(start_line));
    }
    let mut length = None;
    let mut connection = None;
    loop {
        let line = read_line_bounded(r, &mut budget).map_err(|e| match e {
            HttpError::Closed => io::Error::from(io::ErrorKind::UnexpectedEof).into(),
            e => e,
        })?;
        if line.is_empty() {
            break;
        }
        let Some((name, value)) = line.split_once(':') else {
            continue;
        };
        let value = value.trim();
        if name.trim().eq_ignore_ascii_case("content-length") {
            let n: usize = value
                .parse()
                .map_err(|_| HttpError::BadLength(value.into()))?;
            if n > max_body {
                return Err(HttpError::BadLength(value.into()));
            }
            length = Some(n);
        } else if name.trim().eq_ignore_ascii_case("connection") {
            connection = Some(value.to_ascii_lowercase());
        }
    }
    let length = length.ok_or(HttpError::NoLength)?;
    let mut body = vec![0; length];
    io::Read::read_exact(r, &mut body)?;
    let keep_alive = match connection.as_deref() {
        Some("close") => false,
        Some("keep-alive") => true,
        _ => !version_1_0,
    };
    Ok(Message {
        start_line,
        keep_alive,
        body,
    })
}

/// Parses one message from the start of `buf` (sans-IO, for the node's event-loop server):
/// `Ok(None)` while it is incomplete, else the message and the bytes it used. Bounded as
/// [`read_message_limited`] is: a head over [`MAX_HEAD`] or a body over `max_body` is an error
/// as soon as the buffer shows it, before the rest arrives.
pub fn parse_message(buf: &[u8], max_body: usize) -> Result<Option<(Message, usize)>, HttpError> {
    let mut rest = buf;
    match read_message_limited(&mut rest, max_body) {
        Ok(m) => Ok(Some((m, buf.len() - rest.len()))),
        // Over a slice, "closed" and an early end both mean: not all here yet.
        Err(HttpError::Closed) => Ok(None),
        Err(HttpError::Io(e)) if e.kind() == io::ErrorKind::UnexpectedEof => Ok(None),
        Err(e) => Err(e),
    }
}

/// Writes an XML-RPC POST request.
pub fn write_request(w: &mut impl Write, host: &str, body: &str) -> io::Result<()> {
    let head = format!(
        "POST / HTTP/1.1\r\nUser-Agent: serocs\r\nHost: {host}\r\nContent-Type: text/xml\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    w.write_all(head.as_bytes())?;
    w.write_all(body.as_bytes())?;
    w.flush()
}

/// Writes a 200 response with an XML body.
pub fn write_response(w: &mut impl Write, body: &str, keep_alive: bool) -> io::Result<()> {
    let head = format!(
        "HTTP/1.1 200 OK\r\nServer: serocs\r\nContent-Type: text/xml\r\nContent-Length: {}\r\nConnection: {}\r\n\r\n",
        body.len(),
        if keep_alive { "keep-alive" } else { "close" }
    );
    w.write_all(head.as_bytes())?;
    w.write_all(body.as_bytes())?;
    w.flush()
}

/// The status code of a response start line.
pub fn status_of(start_line: &str) -> Result<u16, HttpError> {
    start_line
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| HttpError::BadStartLine(start_line.into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_roscpp_request_with_lowercase_content_length() {
        let raw = b"POST / HTTP/1.1\r\nUser-Agent: XMLRPC++ 0.7\r\nHost: 127.0.0.1:37445\r\nContent-Type: text/xml\r\nContent-length: 5\r\n\r\nhelloPOST";
        let mut r = io::BufReader::new(&raw[..]);
        let m = read_message(&mut r).unwrap();
        assert_eq!(m.body, b"hello");
        assert!(m.keep_alive);
        assert_eq!(m.start_line, "POST / HTTP/1.1");
    }

    #[test]
    fn http_1_0_closes_and_connection_close_is_honoured() {
        let raw = b"HTTP/1.0 200 OK\r\ncontent-length: 0\r\n\r\n";
        assert!(
            !read_message(&mut io::BufReader::new(&raw[..]))
                .unwrap()
                .keep_alive
        );
        let raw = b"POST / HTTP/1.1\r\nConnection: close\r\nCONTENT-LENGTH: 0\r\n\r\n";
        assert!(
            !read_message(&mut io::BufReader::new(&raw[..]))
                .unwrap()
                .keep_alive
        );
    }

    #[test]
    fn hostile_heads_are_rejected() {
        let raw = b"POST / HTTP/1.1\r\n\r\n";
        assert!(matches!(
            read_message(&mut io::BufReader::new(&raw[..])),
            Err(HttpError::NoLength)
        ));
        let raw = b"POST / HTTP/1.1\r\nContent-Length: 999999999999\r\n\r\n";
        assert!(matches!(
            read_message(&mut io::BufReader::new(&raw[..])),
            Err(HttpError::BadLength(_))
        ));
        let raw = b"POST / HTTP/1.1\r\nContent-Length: 2000000\r\n\r\n";
        assert!(matches!(
            read_message_limited(&mut io::BufReader::new(&raw[..]), MAX_REQUEST_BODY),
            Err(HttpError::BadLength(_))
        ));
        let long = vec![b'a'; MAX_HEAD + 10];
        assert!(matches!(
            read_message(&mut io::BufReader::new(&long[..])),
            Err(HttpError::HeadTooLong)
        ));
        assert!(matches!(
            read_message(&mut io::BufReader::new(&b""[..])),
            Err(HttpError::Closed)
        ));
    }

    #[test]
    fn a_buffered_request_parses_only_when_complete() {
        let raw = b"POST / HTTP/1.1\r\nContent-Length: 5\r\n\r\nhelloPOST / HTTP/1.1\r\n";
        let head_end = raw.len() - b"helloPOST / HTTP/1.1\r\n".len();
        for cut in [0, 1, 10, head_end, head_end + 4] {
            assert!(
                parse_message(&raw[..cut], MAX_REQUEST_BODY)
                    .unwrap()
                    .is_none(),
                "{cut} bytes are not a request yet"
            );
        }
        let (m, used) = parse_message(raw, MAX_REQUEST_BODY).unwrap().unwrap();
        assert_eq!(m.body, b"hello");
        assert_eq!(
            used,
            head_end + 5,
            "the next request's bytes stay in the buffer"
        );
        // Bounds apply to a partial buffer: an oversized length is refused at once.
        let huge = b"POST / HTTP/1.1\r\nContent-Length: 2000000\r\n\r\n";
        assert!(matches!(
            parse_message(huge, MAX_REQUEST_BODY),
            Err(HttpError::BadLength(_))
        ));
        let long = vec![b'a'; MAX_HEAD + 1];
        assert!(matches!(
            parse_message(&long, MAX_REQUEST_BODY),
            Err(HttpError::HeadTooLong)
        ));
    }

    #[test]
    fn writes_content_length_with_one_space() {
        let mut out = Vec::new();
        write_request(&mut out, "h:1", "abc").unwrap();
        let text = String::from_utf8(out).unwrap();
        assert!(text.contains("\r\nContent-Length: 3\r\n"));
        assert!(text.ends_with("\r\n\r\nabc"));
    }
}
