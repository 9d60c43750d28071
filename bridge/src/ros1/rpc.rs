//! A blocking XML-RPC client over one short-lived HTTP connection per call, with timeouts, and
//! the ROS reply convention `[code, statusMessage, value]` (notes §2.1).

use super::http;
use super::xmlrpc::{self, Value, XmlRpcError};
use std::io::BufReader;
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

/// Why a call failed.
#[derive(Debug, thiserror::Error)]
pub enum RpcError {
    /// The URI is not `http://host:port[/]`.
    #[error("bad XML-RPC URI {0:?}")]
    BadUri(String),
    /// Connecting, writing or reading failed (peer down, timeout).
    #[error("transport to {uri}: {source}")]
    Transport {
        /// The peer.
        uri: String,
        /// The HTTP or socket error.
        source: http::HttpError,
    },
    /// The reply was not a valid XML-RPC response (or was a fault).
    #[error("XML-RPC from {uri}: {source}")]
    Xml {
        /// The peer.
        uri: String,
        /// What was wrong.
        source: XmlRpcError,
    },
    /// The reply was not `[int, string, value]`.
    #[error("reply from {uri} is not [code, message, value]: {value:?}")]
    Shape {
        /// The peer.
        uri: String,
        /// What came back.
        value: Value,
    },
    /// The ROS status code was not 1.
    #[error("{method} on {uri}: code {code}: {message}")]
    Ros {
        /// The method.
        method: String,
        /// The peer.
        uri: String,
        /// 0 (failure) or -1 (error).
        code: i32,
        /// The status message.
        message: String,
    },
}

/// Splits `http://host:port/` into `(host, port)`.
pub fn parse_http_uri(uri: &str) -> Result<(String, u16), RpcError> {
    let bad = || RpcError::BadUri(uri.to_string());
    let rest = uri.strip_prefix("http://").ok_or_else(bad)?;
    let authority = rest.split('/').next().ok_or_else(bad)?;
    let (host, port) = authority.rsplit_once(':').ok_or_else(bad)?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    Ok((host.to_string(), port.parse().map_err(|_| bad())?))
}

/// Calls `method` on `uri` and returns the raw XML-RPC result value.
pub fn call_raw(
    uri: &str,
    method: &str,
    params: &[Value],
    timeout: Duration,
) -> Result<Value, RpcError> {
    let (host, port) = parse_http_uri(uri)?;
    let transport = |e: std::io::Error| RpcError::Transport {
        uri: uri.to_string(),
        source: e.into(),
    };
    let addr = (host.as_str(), port)
        .to_socket_addrs()
        .map_err(transport)?
        .next()
        .ok_or_else(|| RpcError::BadUri(uri.to_string()))?;
    let stream = TcpStream::connect_timeout(&addr, timeout).map_err(transport)?;
    stream.set_read_timeout(Some(timeout)).map_err(transport)?;
    stream.set_write_timeout(Some(timeout)).map_err(transport)?;
    let _ = stream.set_nodelay(true);
    let body = xmlrpc::encode_call(method, params);
    http::write_request(&mut &stream, &format!("{host}:{port}"), &body).map_err(transport)?;
    let reply =
        http::read_message(&mut BufReader::new(&stream)).map_err(|e| RpcError::Transport {
            uri: uri.to_string(),
            source: e,
        })?;
    let status = http::status_of(&reply.start_line).map_err(|e| RpcError::Transport {
        uri: uri.to_string(),
        source: e,
    })?;
    if status != 200 {
        return Err(RpcError::Transport {
            uri: uri.to_string(),
            source: http::HttpError::Status(status),
        });
    }
    xmlrpc::parse_response(&reply.body).map_err(|e| RpcError::Xml {
        uri: uri.to_string(),
        source: e,
    })
}

/// Calls a ROS API method and returns `value` when `code == 1`.
pub fn call(
    uri: &str,
    method: &str,
    params: &[Value],
    timeout: Duration,
) -> Result<Value, RpcError> {
    let reply = call_raw(uri, method, params, timeout)?;
    match reply {
        Value::Array(mut items) if items.len() == 3 => {
            let value = items.pop().expect("3 items");
            let message = items.pop().expect("2 items");
            let code = items.pop().expect("1 item");
            match (code, message) {
                (Value::Int(1), _) => Ok(value),
                (Value::Int(code), message) => Err(RpcError::Ros {
                    method: method.to_string(),
                    uri: uri.to_string(),
                    code,
                    message: message.as_str().unwrap_or_default().to_string(),
                }),
                (code, message) => Err(RpcError::Shape {
                    uri: uri.to_string(),
                    value: Value::Array(vec![code, message, value]),
                }),
            }
        }
        other => Err(RpcError::Shape {
            uri: uri.to_string(),
            value: other,
        }),
    }
}

/// A ROS reply `[code, message, value]`.
pub fn reply(code: i32, message: &str, value: Value) -> Value {
    Value::Array(vec![Value::Int(code), Value::str(message), value])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_node_uris() {
        assert_eq!(
            parse_http_uri("http://127.0.0.1:11311/").unwrap(),
            ("127.0.0.1".into(), 11311)
        );
        assert_eq!(
            parse_http_uri("http://lab-pc:40000").unwrap(),
            ("lab-pc".into(), 40000)
        );
        assert_eq!(
            parse_http_uri("http://[::1]:5/").unwrap(),
            ("::1".into(), 5)
        );
        assert!(parse_http_uri("rosrpc://x:1").is_err());
        assert!(parse_http_uri("http://x/").is_err());
    }
}
