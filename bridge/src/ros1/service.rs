//! TCPROS services (wiki.ros.org/ROS/TCPROS, "Services"; ros_comm rospy `tcpros_service.py`,
//! roscpp `service_client_link.cpp`): the server side, on the node's one TCPROS port (as
//! roscpp does), announced to the master as `rosrpc://host:port`.
//!
//! Sans-IO first: [`check_client_header`] classifies a client's connection header (a probe
//! from `rosservice info/type`, a call, a persistent call, or a refusal with rospy's error
//! text), [`reply_header`] is the server's header, [`encode_response`] frames a reply (one
//! `ok` byte, then the `u32`-length-prefixed serialised response, or an error text when `ok`
//! is 0) and [`read_request`] reads one bounded request frame. [`serve`] is the thin
//! transport: one thread per connection once its header is complete (the handshake runs on
//! the TCPROS event loop, [`super::tcpros`]), at most [`MAX_SERVICE_CONNECTIONS`] at once, a
//! non-persistent connection closed after its one response.

use super::header::Header;
use serocs_ros1_msgs::{RosMessage, RosService};
use std::io::{self, Read, Write};
use std::net::TcpStream;
use std::sync::atomic::AtomicBool;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

/// Most service connections served at once (all services of the node). A service call can
/// wait up to a second for the control loop, so a burst of callers is bounded here rather
/// than by threads; one more is refused with an error header.
pub const MAX_SERVICE_CONNECTIONS: usize = 8;

/// Largest request body accepted, bytes (std_srvs/Trigger's request is empty).
pub const MAX_REQUEST: usize = 64 * 1024;

/// A persistent connection idle this long is closed.
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(10);

/// What a client's connection header asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClientRequest {
    /// `probe=1`: the server's header only, no call (`rosservice info`, `rosservice type`).
    Probe,
    /// A call; `persistent` keeps the connection for more calls.
    Call {
        /// `persistent=1`.
        persistent: bool,
    },
}

/// Checks a client's connection header against one service (rospy `tcpros_service.py`):
/// `callerid`, `service` and `md5sum` required, `md5sum` ours or `*` (a probe sends `*`).
/// `Err` carries the text of the `error=` reply header.
pub fn check_client_header(
    header: &Header,
    service: &str,
    md5sum: &str,
) -> Result<ClientRequest, String> {
    let (Some(caller), Some(their_service), Some(their_md5)) = (
        header.get("callerid"),
        header.get("service"),
        header.get("md5sum"),
    ) else {
        return Err(
            "service connection header did not have the required elements: callerid, service, md5sum"
                .into(),
        );
    };
    if their_service != service {
        return Err(format!(
            "request from [{caller}]: service [{their_service}] is not provided here"
        ));
    }
    if their_md5 != "*" && their_md5 != md5sum {
        return Err(format!(
            "request from [{caller}]: md5sums do not match: [{their_md5}] vs. [{md5sum}]"
        ));
    }
    if header.get("probe") == Some("1") {
        return Ok(ClientRequest::Probe);
    }
    Ok(ClientRequest::Call {
        persistent: header.get("persistent") == Some("1"),
    })
}

/// The server's reply header: rospy's fields (`callerid`, `md5sum`, `service`, `type`) plus
/// roscpp's `request_type` / `response_type`.
pub fn reply_header<S: RosService>(caller_id: &str, service: &str) -> Header {
    Header::new([
        ("callerid", caller_id),
        ("md5sum", S::MD5SUM),
        ("request_type", <S::Request as RosMessage>::TYPE),
        ("response_type", <S::Response as RosMessage>::TYPE),
        ("service", service),
        ("type", S::TYPE),
    ])
}

/// One response frame: `ok=1` + the length-prefixed serialised response, or `ok=0` + the
/// length-prefixed error text (what rospy sends; `rosservice call` prints it).
pub fn encode_response(result: &Result<Vec<u8>, String>) -> Vec<u8> {
    let (ok, body) = match result {
        Ok(bytes) => (1u8, bytes.as_slice()),
        Err(text) => (0u8, text.as_bytes()),
    };
    let mut out = Vec::with_capacity(5 + body.len());
    out.push(ok);
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(body);
    out
}

/// Reads one request frame (`u32` length + body), refusing more than [`MAX_REQUEST`] bytes
/// before allocating. `Ok(None)` when the client closed the connection between calls.
pub fn read_request(r: &mut impl Read) -> io::Result<Option<Vec<u8>>> {
    let mut len = [0u8; 4];
    match r.read_exact(&mut len) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => return Ok(None),
        Err(e) => return Err(e),
    }
    let len = u32::from_le_bytes(len) as usize;
    if len > MAX_REQUEST {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("service request of {len} bytes exceeds {MAX_REQUEST}"),
        ));
    }
    let mut body = vec![0; len];
    r.read_exact(&mut body)?;
    Ok(Some(body))
}

/// A service's handler, type-erased: request bytes in, response bytes (or an error text) out.
pub(crate) type Handler = Box<dyn Fn(&[u8]) -> Result<Vec<u8>, String> + Send + Sync>;

/// One advertised service.
pub(crate) struct SrvEntry {
    pub(crate) name: String,
    pub(crate) md5sum: &'static str,
    pub(crate) registered: AtomicBool,
    header: fn(&str, &str) -> Header,
    handler: Handler,
    calls: AtomicUsize,
}

impl SrvEntry {
    /// A service of type `S` answering with `handler` (called on the connection's thread).
    pub(crate) fn new<S: RosService>(
        name: String,
        handler: impl Fn(S::Request) -> Result<S::Response, String> + Send + Sync + 'static,
    ) -> Self {
        Self {
            name,
            md5sum: S::MD5SUM,
            registered: AtomicBool::new(false),
            header: reply_header::<S>,
            handler: Box::new(move |bytes| {
                let request = S::Request::from_bytes(bytes)
                    .map_err(|e| format!("malformed {} request: {e}", S::TYPE))?;
                handler(request).map(|r| r.to_bytes())
            }),
            calls: AtomicUsize::new(0),
        }
    }

    /// Calls answered so far.
    pub(crate) fn calls(&self) -> usize {
        self.calls.load(Ordering::Relaxed)
    }
}

/// Serves one service connection whose header is already read (`already_read`: the bytes
/// that came in behind the header, the start of the first request): the handshake, then one
/// call (or, persistent, calls until the client closes, idles out, or the node stops).
pub(crate) fn serve(
    stream: &TcpStream,
    already_read: &[u8],
    header: &Header,
    entry: &SrvEntry,
    caller_id: &str,
    stop: &AtomicBool,
) -> io::Result<()> {
    let request = match check_client_header(header, &entry.name, entry.md5sum) {
        Ok(r) => r,
        Err(text) => {
            crate::throttled!(WARN, service = %entry.name, "refusing a service client: {text}");
            return Header::new([("error", text)]).write_to(&mut &*stream);
        }
    };
    (entry.header)(caller_id, &entry.name).write_to(&mut &*stream)?;
    let ClientRequest::Call { persistent } = request else {
        return Ok(());
    };
    stream.set_read_timeout(Some(IDLE_TIMEOUT))?;
    let caller = header.get("callerid").unwrap_or("?");
    let mut input = already_read.chain(stream);
    while !stop.load(Ordering::Relaxed) {
        let Some(body) = read_request(&mut input)? else {
            return Ok(());
        };
        let result = (entry.handler)(&body);
        entry.calls.fetch_add(1, Ordering::Relaxed);
        tracing::debug!(service = %entry.name, caller, ok = result.is_ok(), "service call");
        let mut w = stream;
        w.write_all(&encode_response(&result))?;
        w.flush()?;
        if !persistent {
            return Ok(());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serocs_ros1_msgs::std_srvs::{Trigger, TriggerResponse};

    fn client(fields: &[(&str, &str)]) -> Header {
        Header::new(fields.iter().copied())
    }

    const MD5: &str = "937c9679a518e3a18d831e57125ea522";

    #[test]
    fn a_probe_a_call_and_a_persistent_call() {
        let probe = client(&[
            ("callerid", "/rosservice"),
            ("service", "/serocs/stop"),
            ("md5sum", "*"),
            ("probe", "1"),
        ]);
        assert_eq!(
            check_client_header(&probe, "/serocs/stop", MD5),
            Ok(ClientRequest::Probe)
        );
        let call = client(&[
            ("callerid", "/rosservice"),
            ("service", "/serocs/stop"),
            ("md5sum", MD5),
        ]);
        assert_eq!(
            check_client_header(&call, "/serocs/stop", MD5),
            Ok(ClientRequest::Call { persistent: false })
        );
        let mut persistent = call.clone();
        persistent.fields.push(("persistent".into(), "1".into()));
        assert_eq!(
            check_client_header(&persistent, "/serocs/stop", MD5),
            Ok(ClientRequest::Call { persistent: true })
        );
    }

    #[test]
    fn refusals_carry_rospys_texts() {
        let wrong = client(&[
            ("callerid", "/probe"),
            ("service", "/serocs/stop"),
            ("md5sum", "0123"),
        ]);
        assert_eq!(
            check_client_header(&wrong, "/serocs/stop", MD5).unwrap_err(),
            format!("request from [/probe]: md5sums do not match: [0123] vs. [{MD5}]")
        );
        let incomplete = client(&[("callerid", "/probe"), ("service", "/serocs/stop")]);
        assert!(
            check_client_header(&incomplete, "/serocs/stop", MD5)
                .unwrap_err()
                .contains("required")
        );
        let other = client(&[
            ("callerid", "/probe"),
            ("service", "/serocs/resume"),
            ("md5sum", MD5),
        ]);
        assert!(check_client_header(&other, "/serocs/stop", MD5).is_err());
    }

    #[test]
    fn the_reply_header_names_the_type_both_ways() {
        let h = reply_header::<Trigger>("/serocs", "/serocs/stop");
        assert_eq!(h.get("type"), Some("std_srvs/Trigger"));
        assert_eq!(h.get("md5sum"), Some(MD5));
        assert_eq!(h.get("request_type"), Some("std_srvs/TriggerRequest"));
        assert_eq!(h.get("response_type"), Some("std_srvs/TriggerResponse"));
        assert_eq!(h.get("service"), Some("/serocs/stop"));
        assert_eq!(h.get("callerid"), Some("/serocs"));
    }

    #[test]
    fn response_frames_ok_and_error() {
        let body = TriggerResponse {
            success: false,
            message: "no".into(),
        }
        .to_bytes();
        assert_eq!(
            encode_response(&Ok(body)),
            [1, 7, 0, 0, 0, 0, 2, 0, 0, 0, b'n', b'o']
        );
        assert_eq!(
            encode_response(&Err("bad".into())),
            [0, 3, 0, 0, 0, b'b', b'a', b'd']
        );
    }

    #[test]
    fn request_frames_are_bounded() {
        let mut ok: &[u8] = &[2, 0, 0, 0, 7, 8];
        assert_eq!(read_request(&mut ok).unwrap(), Some(vec![7, 8]));
        let mut closed: &[u8] = &[];
        assert_eq!(read_request(&mut closed).unwrap(), None);
        let mut huge: &[u8] = &[0xff, 0xff, 0xff, 0xff];
        assert!(read_request(&mut huge).is_err());
        let mut short: &[u8] = &[4, 0, 0, 0, 1];
        assert!(read_request(&mut short).is_err());
    }

    #[test]
    fn the_handler_decodes_and_encodes() {
        let entry = SrvEntry::new::<Trigger>("/s".into(), |_| {
            Ok(TriggerResponse {
                success: true,
                message: "done".into(),
            })
        });
        let bytes = (entry.handler)(&[]).unwrap();
        assert_eq!(TriggerResponse::from_bytes(&bytes).unwrap().message, "done");
        // A request with trailing bytes is malformed, answered with an error text.
        assert!(
            (entry.handler)(&[1])
                .unwrap_err()
                .contains("malformed std_srvs/Trigger request")
        );
    }
}
