//! The node's (slave) XML-RPC API (wiki.ros.org/ROS/Slave_API, notes §5): the methods the
//! master and the tools call — requestTopic, publisherUpdate, paramUpdate, getBusInfo,
//! getBusStats, getPid, getMasterUri, getName, getSubscriptions, getPublications, shutdown —
//! with rospy's reply shapes, and a Fault for anything else (an HTTP error would crash the
//! Python tools).

use super::node::Inner;
use super::rpc::reply;
use super::server::{
    Backoff, ClosureLog, Conn, ConnTable, Entry, Limits, ReadOutcome, accept_pending,
};
use super::xmlrpc::{self, MethodCall, Value};
use super::{http, subscriber};
use std::net::TcpListener;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// Most XML-RPC connections held at once (all peers); a new one over the cap closes the
/// oldest idle one first ([`super::server`]).
pub const MAX_XMLRPC_CONNECTIONS: usize = 64;
/// Most XML-RPC connections held at once from one peer address. Every local tool shares
/// 127.0.0.1, so this is a flood bound, not a per-tool one: over it the peer's oldest idle
/// connection is closed, so a new tool connection is always served.
pub const MAX_XMLRPC_PER_PEER: usize = 32;
/// A request (request line, headers and body) must arrive, and its response be taken,
/// within this long of its first byte, however slowly the bytes trickle in.
pub const REQUEST_DEADLINE: Duration = Duration::from_secs(2);
/// An idle keep-alive connection is closed after this long.
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(10);

fn clamp_i32(v: u64) -> Value {
    Value::Int(i32::try_from(v).unwrap_or(i32::MAX))
}

fn bool_of(b: bool) -> Value {
    Value::Bool(b)
}

/// Answers one call; returns the XML of the response (a value or a fault).
pub(crate) fn dispatch(inner: &Inner, call: &MethodCall) -> String {
    let p = &call.params;
    let s = |i: usize| p.get(i).and_then(Value::as_str);
    let value = match call.method.as_str() {
        "getPid" => reply(1, "", Value::Int(std::process::id() as i32)),
        "getName" => reply(1, "", Value::str(inner.names.node_name())),
        "getMasterUri" => reply(1, &inner.master.uri, Value::str(&inner.master.uri)),
        "getPublications" => {
            let list = inner
                .publications()
                .iter()
                .map(|t| Value::Array(vec![Value::str(&t.name), Value::str(t.msg_type)]))
                .collect();
            reply(1, "publications", Value::Array(list))
        }
        "getSubscriptions" => {
            let list = inner
                .subscriptions()
                .iter()
                .map(|t| Value::Array(vec![Value::str(&t.name), Value::str(t.msg_type)]))
                .collect();
            reply(1, "subscriptions", Value::Array(list))
        }
        "requestTopic" => match (s(1), p.get(2).and_then(Value::as_array)) {
            (Some(topic), Some(protocols)) => {
                let tcpros = protocols.iter().any(|proto| {
                    proto
                        .as_array()
                        .and_then(|a| a.first())
                        .and_then(Value::as_str)
                        == Some("TCPROS")
                });
                if inner.publication(topic).is_none() {
                    reply(
                        -1,
                        &format!("Not a publisher of [{topic}]"),
                        Value::Array(vec![]),
                    )
                } else if !tcpros {
                    reply(
                        0,
                        "no supported protocol implementations",
                        Value::Array(vec![]),
                    )
                } else {
                    reply(
                        1,
                        &format!("ready on {}:{}", inner.host, inner.tcpros_port),
                        Value::Array(vec![
                            Value::str("TCPROS"),
                            Value::str(&inner.host),
                            Value::Int(i32::from(inner.tcpros_port)),
                        ]),
                    )
                }
            }
            _ => reply(
                -1,
                "requestTopic needs (caller_id, topic, protocols)",
                Value::Int(0),
            ),
        },
        "publisherUpdate" => match (s(1), p.get(2).and_then(Value::as_array)) {
            (Some(topic), Some(uris)) => {
                let uris: Vec<String> = uris
                    .iter()
                    .filter_map(|u| u.as_str().map(str::to_string))
                    .take(subscriber::MAX_LINKS_PER_TOPIC)
                    .collect();
                match inner.subscription(topic) {
                    Some(sub) => {
                        sub.reconcile(&uris, &inner.link_context());
                        reply(1, "", Value::Int(0))
                    }
                    None => reply(0, &format!("not subscribed to [{topic}]"), Value::Int(0)),
                }
            }
            _ => reply(
                -1,
                "publisherUpdate needs (caller_id, topic, publishers)",
                Value::Int(0),
            ),
        },
        "paramUpdate" => reply(-1, "not subscribed", Value::Int(0)),
        "getBusInfo" => reply(1, "bus info", Value::Array(bus_info(inner))),
        "getBusStats" => reply(1, "", bus_stats(inner)),
        "shutdown" => {
            let why = s(1).unwrap_or("");
            tracing::warn!(
                caller = s(0).unwrap_or(""),
                "shutdown requested over XML-RPC: {why}"
            );
            inner.request_shutdown(s(0).unwrap_or(""), why);
            reply(1, "shutdown", Value::Int(0))
        }
        other => return xmlrpc::encode_fault(-1, &format!("{other}: unknown method name")),
    };
    xmlrpc::encode_response(&value)
}

fn bus_info(inner: &Inner) -> Vec<Value> {
    let mut out = Vec::new();
    for topic in inner.publications() {
        for c in topic.connections() {
            out.push(Value::Array(vec![
                Value::Int(c.id as i32),
                Value::str(&c.subscriber),
                Value::str("o"),
                Value::str("TCPROS"),
                Value::str(&topic.name),
                bool_of(c.connected.load(Ordering::Relaxed)),
                Value::str(format!(
                    "TCPROS connection on port {} to [{}]",
                    inner.tcpros_port, c.peer
                )),
            ]));
        }
    }
    for topic in inner.subscriptions() {
        for l in topic.links() {
            out.push(Value::Array(vec![
                Value::Int(l.id as i32),
                Value::str(&l.uri),
                Value::str("i"),
                Value::str("TCPROS"),
                Value::str(&topic.name),
                bool_of(l.connected.load(Ordering::Relaxed)),
                Value::str(format!("TCPROS connection to [{}]", l.uri)),
            ]));
        }
    }
    out
}

fn bus_stats(inner: &Inner) -> Value {
    let pubs = inner
        .publications()
        .iter()
        .map(|t| {
            let conns = t.connections();
            let total: u64 = conns
                .iter()
                .map(|c| c.bytes_sent.load(Ordering::Relaxed))
                .sum();
            let per: Vec<Value> = conns
                .iter()
                .map(|c| {
                    Value::Array(vec![
                        Value::Int(c.id as i32),
                        clamp_i32(c.bytes_sent.load(Ordering::Relaxed)),
                        clamp_i32(c.msgs_sent.load(Ordering::Relaxed)),
                        bool_of(c.connected.load(Ordering::Relaxed)),
                    ])
                })
                .collect();
            Value::Array(vec![
                Value::str(&t.name),
                clamp_i32(total),
                Value::Array(per),
            ])
        })
        .collect();
    let subs = inner
        .subscriptions()
        .iter()
        .map(|t| {
            let dropped = t.queue.stats().dropped;
            let per: Vec<Value> = t
                .links()
                .iter()
                .map(|l| {
                    Value::Array(vec![
                        Value::Int(l.id as i32),
                        clamp_i32(l.bytes_received.load(Ordering::Relaxed)),
                        clamp_i32(dropped),
                        bool_of(l.connected.load(Ordering::Relaxed)),
                    ])
                })
                .collect();
            Value::Array(vec![Value::str(&t.name), Value::Array(per)])
        })
        .collect();
    Value::Array(vec![
        Value::Array(pubs),
        Value::Array(subs),
        Value::Array(vec![]),
    ])
}

/// The XML-RPC server: one thread, one [`ConnTable`], non-blocking sockets (see
/// [`super::server`] for why). Returns when the node stops.
pub(crate) fn serve(listener: TcpListener, inner: Arc<Inner>) {
    let counters = &inner.server_stats.xmlrpc;
    let mut table = ConnTable::new(LIMITS);
    let mut log = ClosureLog::default();
    let mut backoff = Backoff::default();
    while !inner.stopped() {
        let now = Instant::now();
        let mut progressed =
            accept_pending(&listener, &mut table, &mut log, "XML-RPC", now, |stream| {
                let _ = stream.set_nodelay(true);
                Ok(XmlConn {
                    io: Conn::new(stream)?,
                    close_after: false,
                })
            });
        table.retain_mut(|e| match step(e, &inner, now) {
            Step::Progress => {
                progressed = true;
                true
            }
            Step::Quiet => true,
            Step::Close => {
                progressed = true;
                false
            }
        });
        for (_, why) in table.expire(now) {
            log.log("XML-RPC", why, now);
        }
        counters.store(&table);
        backoff.pause(progressed);
    }
    counters.store(&table);
    drop(table.drain());
}

/// The XML-RPC server's bounds (docs/ros1.md "Guarantees and limits").
pub const LIMITS: Limits = Limits {
    max_connections: MAX_XMLRPC_CONNECTIONS,
    max_per_peer: MAX_XMLRPC_PER_PEER,
    request_deadline: REQUEST_DEADLINE,
    idle_timeout: IDLE_TIMEOUT,
};

struct XmlConn {
    io: Conn,
    close_after: bool,
}

enum Step {
    Progress,
    Quiet,
    Close,
}

/// One pass over one connection: send what is pending, read what arrived, answer a request
/// once it is complete.
fn step(e: &mut Entry<XmlConn>, inner: &Inner, now: Instant) -> Step {
    let mut progressed = false;
    if e.conn.io.sending() {
        match e.conn.io.flush_some() {
            Ok(true) if e.conn.close_after => return Step::Close,
            Ok(true) => {
                e.finish(now);
                progressed = true;
            }
            Ok(false) => return Step::Quiet,
            Err(_) => return Step::Close,
        }
    }
    let eof = match e.conn.io.read_some(http::MAX_HEAD + http::MAX_REQUEST_BODY) {
        ReadOutcome::Data(n) => {
            progressed |= n > 0;
            false
        }
        ReadOutcome::WouldBlock => false,
        ReadOutcome::Eof => true,
        ReadOutcome::Failed => return Step::Close,
    };
    if !e.conn.io.input.is_empty() {
        // Bytes of a request are here: its deadline runs from the first of them.
        e.begin(now);
        let answer = match http::parse_message(&e.conn.io.input, http::MAX_REQUEST_BODY) {
            Ok(None) => None,
            Ok(Some((request, used))) => {
                e.conn.io.input.drain(..used);
                let body = match xmlrpc::parse_call(&request.body) {
                    Ok(call) => dispatch(inner, &call),
                    Err(err) => {
                        inner.server_stats.xmlrpc.count_malformed();
                        crate::throttled!(WARN, "malformed XML-RPC call: {err}");
                        xmlrpc::encode_fault(-1, &format!("malformed XML-RPC call: {err}"))
                    }
                };
                Some((body, request.keep_alive))
            }
            Err(err) => {
                inner.server_stats.xmlrpc.count_malformed();
                crate::throttled!(WARN, "XML-RPC request rejected: {err}");
                e.conn.io.input.clear();
                Some((xmlrpc::encode_fault(-1, &err.to_string()), false))
            }
        };
        if let Some((body, keep_alive)) = answer {
            let mut out = Vec::with_capacity(body.len() + 160);
            // Writing into a Vec cannot fail.
            let _ = http::write_response(&mut out, &body, keep_alive);
            e.conn.io.queue(&out);
            e.conn.close_after = !keep_alive || eof;
            return match e.conn.io.flush_some() {
                Ok(true) if e.conn.close_after => Step::Close,
                Ok(true) => {
                    e.finish(now);
                    Step::Progress
                }
                Ok(false) => Step::Progress,
                Err(_) => Step::Close,
            };
        }
    }
    if eof {
        // The peer is done sending; a partial request can never complete.
        return Step::Close;
    }
    if progressed {
        Step::Progress
    } else {
        Step::Quiet
    }
}

#[cfg(test)]
mod tests {
    use super::super::node::{Node, NodeOptions};
    use super::super::rpc;
    use super::*;
    use std::io::{Read, Write};
    use std::net::TcpStream;

    fn node(name: &str) -> (Node, String) {
        // No master needed: the node serves its slave API regardless.
        let node = Node::start(NodeOptions::loopback("http://127.0.0.1:1/", name)).unwrap();
        let addr = node
            .uri()
            .trim_start_matches("http://")
            .trim_end_matches('/')
            .to_string();
        (node, addr)
    }

    #[test]
    fn a_trickled_request_is_cut_at_the_deadline() {
        let (node, addr) = node("trickle");
        let s = TcpStream::connect(&addr).unwrap();
        s.set_read_timeout(Some(Duration::from_millis(300)))
            .unwrap();
        let head = b"POST / HTTP/1.1\r\nContent-Length: 10\r\n";
        let mut cut = false;
        // One byte every 300 ms, 12 at most (3.6 s): cut at 2 s despite the steady trickle.
        for &byte in head.iter().take(12) {
            if (&s).write_all(&[byte]).is_err() {
                cut = true;
                break;
            }
            let mut buf = [0u8; 64];
            match (&s).read(&mut buf) {
                Ok(0) => {
                    cut = true;
                    break;
                }
                Ok(_) => panic!("no answer is due to half a request"),
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => {
                    cut = true;
                    break;
                }
                Err(_) => {}
            }
        }
        assert!(cut, "the trickling connection was never cut");
        let stats = node.server_stats().xmlrpc.snapshot();
        assert_eq!(stats.deadline, 1, "{stats:?}");
        // The server still answers.
        let uri = node.uri().to_string();
        let pid = rpc::call_raw(&uri, "getPid", &[Value::str("/t")], Duration::from_secs(5));
        assert!(pid.is_ok(), "{pid:?}");
        node.shutdown();
    }

    #[test]
    fn a_flood_of_idle_connections_displaces_itself_and_calls_go_through() {
        let (node, addr) = node("flood");
        let idle: Vec<TcpStream> = (0..200)
            .map(|_| TcpStream::connect(&addr).unwrap())
            .collect();
        let uri = node.uri().to_string();
        // Keep-alive: two calls on one connection, then a malformed one gets a Fault.
        let pid = rpc::call(&uri, "getPid", &[Value::str("/t")], Duration::from_secs(5));
        assert_eq!(pid.unwrap(), Value::Int(std::process::id() as i32));
        let name = rpc::call(&uri, "getName", &[Value::str("/t")], Duration::from_secs(5));
        assert_eq!(name.unwrap(), Value::str("/flood"));
        let stats = node.server_stats().xmlrpc.snapshot();
        assert!(
            stats.evicted_idle >= 200 - MAX_XMLRPC_PER_PEER as u64,
            "every displaced connection is counted: {stats:?}"
        );
        assert!(stats.open <= MAX_XMLRPC_PER_PEER as u64, "{stats:?}");
        drop(idle);
        let mut s = TcpStream::connect(&addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        s.write_all(b"POST / HTTP/1.1\r\nContent-Length: 3\r\n\r\n<x>")
            .unwrap();
        let mut reply = Vec::new();
        let _ = s.read_to_end(&mut reply);
        let reply = String::from_utf8_lossy(&reply);
        assert!(
            reply.starts_with("HTTP/1.1 200 OK") && reply.contains("<fault>"),
            "{reply}"
        );
        assert_eq!(node.server_stats().xmlrpc.snapshot().malformed, 1);
        node.shutdown();
    }
}
