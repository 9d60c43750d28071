//! The node's (slave) XML-RPC API (wiki.ros.org/ROS/Slave_API, notes §5): the methods the
//! master and the tools call — requestTopic, publisherUpdate, paramUpdate, getBusInfo,
//! getBusStats, getPid, getMasterUri, getName, getSubscriptions, getPublications, shutdown —
//! with rospy's reply shapes, and a Fault for anything else (an HTTP error would crash the
//! Python tools).

use super::node::Inner;
use super::rpc::reply;
use super::xmlrpc::{self, MethodCall, Value};
use super::{http, subscriber};
use std::io::BufReader;
use std::net::{TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

/// Most XML-RPC connections served at once; more are closed at accept.
pub const MAX_XMLRPC_CONNECTIONS: usize = 32;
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

/// Accept loop of the XML-RPC server; returns when the node stops.
pub(crate) fn serve(listener: TcpListener, inner: Arc<Inner>) {
    let active = Arc::new(AtomicUsize::new(0));
    while !inner.stopped() {
        match listener.accept() {
            Ok((stream, _)) => {
                if active.load(Ordering::Relaxed) >= MAX_XMLRPC_CONNECTIONS {
                    tracing::warn!("XML-RPC connection limit reached; closing a new connection");
                    continue;
                }
                active.fetch_add(1, Ordering::Relaxed);
                let inner = Arc::clone(&inner);
                let active2 = Arc::clone(&active);
                let spawned = std::thread::Builder::new()
                    .name("ros1-xmlrpc".into())
                    .spawn(move || {
                        serve_connection(stream, &inner);
                        active2.fetch_sub(1, Ordering::Relaxed);
                    });
                if spawned.is_err() {
                    active.fetch_sub(1, Ordering::Relaxed);
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => {
                tracing::warn!("XML-RPC accept: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
}

fn serve_connection(stream: TcpStream, inner: &Inner) {
    let _ = stream.set_nonblocking(false);
    let _ = stream.set_read_timeout(Some(IDLE_TIMEOUT));
    let _ = stream.set_write_timeout(Some(IDLE_TIMEOUT));
    let _ = stream.set_nodelay(true);
    let mut reader = BufReader::new(&stream);
    loop {
        let request = match http::read_message_limited(&mut reader, http::MAX_REQUEST_BODY) {
            Ok(r) => r,
            Err(http::HttpError::Closed) => return,
            Err(e) => {
                tracing::debug!("XML-RPC request rejected: {e}");
                let _ = http::write_response(
                    &mut &stream,
                    &xmlrpc::encode_fault(-1, &e.to_string()),
                    false,
                );
                return;
            }
        };
        let body = match xmlrpc::parse_call(&request.body) {
            Ok(call) => dispatch(inner, &call),
            Err(e) => xmlrpc::encode_fault(-1, &format!("malformed XML-RPC call: {e}")),
        };
        if http::write_response(&mut &stream, &body, request.keep_alive).is_err()
            || !request.keep_alive
        {
            return;
        }
    }
}
