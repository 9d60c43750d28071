//! The ROS 1 node: its XML-RPC server, its one TCPROS port, its master registrations and its
//! topics, each on its own threads so nothing here ever blocks the caller.
//!
//! Master absent: [`Node::start`] succeeds anyway; a registrar thread probes the master every
//! [`MASTER_RETRY`], registers every topic once it answers (and again when its pid changes,
//! i.e. it restarted), and [`Node::master_connected`] reports the state. Publishing and the
//! control loop go on regardless.
//!
//! Services ([`Node::advertise_service`]) share the TCPROS port, as in roscpp: a connection
//! header with a `service` field goes to [`super::service::serve`], at most
//! [`super::service::MAX_SERVICE_CONNECTIONS`] at once; they are registered with the master as
//! `rosrpc://host:port` on the same path as the topics (again after a master restart).

use super::master::MasterClient;
use super::names::{self, NameError, Names};
use super::publisher::{PubTopic, Publisher};
use super::server::ServerStats;
use super::service::SrvEntry;
use super::slave;
use super::subscriber::{LinkContext, SubTopic, Subscriber};
use super::xmlrpc::Value;
use crate::sync::lock;
use serocs_ros1_msgs::{RosMessage, RosService, Time, rosgraph_msgs, std_msgs};
use std::collections::BTreeMap;
use std::marker::PhantomData;
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpListener, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the registrar probes an absent master (and re-checks a present one).
pub const MASTER_RETRY: Duration = Duration::from_millis(500);
/// Most established TCPROS connections (all topics) at once; see [`super::tcpros`].
pub use super::tcpros::MAX_TCPROS_CONNECTIONS;
/// Most parameter writes waiting for the master.
pub const MAX_PENDING_PARAMS: usize = 64;

/// How to start a node.
#[derive(Debug, Clone)]
pub struct NodeOptions {
    /// `http://host:port/` of the master (`ROS_MASTER_URI`, `__master:=`).
    pub master_uri: String,
    /// Node name, relative or global (`__name:=`).
    pub name: String,
    /// Namespace (`ROS_NAMESPACE`, `__ns:=`).
    pub namespace: String,
    /// `from:=to` remappings.
    pub remaps: Vec<(String, String)>,
    /// The host put in our URIs (`ROS_HOSTNAME` / `ROS_IP` / `__ip:=`).
    pub advertised_host: String,
    /// Where to bind the XML-RPC and TCPROS ports; `None` binds the advertised host's
    /// address (never 0.0.0.0 unless given here).
    pub bind_ip: Option<IpAddr>,
    /// Per-subscriber-connection queue of a publisher (frames), drop-oldest.
    pub publisher_queue: usize,
    /// Largest message accepted by a subscriber link, bytes.
    pub max_message_len: usize,
    /// Publish our log lines on `/rosout`.
    pub rosout: bool,
}

impl NodeOptions {
    /// Options from the environment (`ROS_MASTER_URI`, `ROS_IP`, `ROS_HOSTNAME`,
    /// `ROS_NAMESPACE`) and ROS command-line arguments (`__name:=`, `__ns:=`, `__master:=`,
    /// `__ip:=`, `from:=to`), the arguments winning.
    pub fn from_env<S: AsRef<str>>(default_name: &str, args: &[S]) -> Self {
        Self::from_env_with(default_name, args, |k| std::env::var(k).ok())
    }

    /// [`from_env`](Self::from_env) with the environment given as a lookup, so a caller can
    /// put its own defaults under it (the run configuration's `ros.master_uri`) and tests
    /// need not change the process environment. Empty values count as unset.
    pub fn from_env_with<S: AsRef<str>>(
        default_name: &str,
        args: &[S],
        lookup: impl Fn(&str) -> Option<String>,
    ) -> Self {
        let env = |k: &str| lookup(k).filter(|v| !v.is_empty());
        let a = names::parse_args(args);
        let host = a.host.clone().unwrap_or_else(|| {
            names::advertised_host(env("ROS_HOSTNAME").as_deref(), env("ROS_IP").as_deref())
        });
        Self {
            master_uri: a
                .master_uri
                .or_else(|| env("ROS_MASTER_URI"))
                .unwrap_or_else(|| "http://localhost:11311".into()),
            name: a.name.unwrap_or_else(|| default_name.to_string()),
            namespace: a
                .namespace
                .or_else(|| env("ROS_NAMESPACE"))
                .unwrap_or_default(),
            remaps: a.remaps,
            advertised_host: host,
            bind_ip: None,
            publisher_queue: 16,
            max_message_len: 16 * 1024 * 1024,
            rosout: true,
        }
    }

    /// Options for a node on loopback talking to `master_uri` (tests, benchmarks).
    pub fn loopback(master_uri: &str, name: &str) -> Self {
        Self {
            master_uri: master_uri.to_string(),
            name: name.to_string(),
            namespace: String::new(),
            remaps: Vec::new(),
            advertised_host: "127.0.0.1".into(),
            bind_ip: None,
            publisher_queue: 16,
            max_message_len: 16 * 1024 * 1024,
            rosout: true,
        }
    }
}

/// A shutdown asked for over the slave API (`shutdown(caller_id, msg)`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShutdownRequest {
    /// The caller's id (`/rosnode` for `rosnode kill`, `/master` for a name clash).
    pub caller: String,
    /// The reason it gave.
    pub reason: String,
}

/// Why a node could not start or an operation was refused.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// A bad node, topic or parameter name.
    #[error(transparent)]
    Name(#[from] NameError),
    /// Binding or resolving failed.
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
    /// The topic is already advertised/subscribed with another type.
    #[error("topic {topic} already used with type {existing}")]
    TypeClash {
        /// The topic.
        topic: String,
        /// Its existing type.
        existing: String,
    },
    /// A master call failed (for calls that need the master now).
    #[error(transparent)]
    Master(#[from] super::rpc::RpcError),
}

#[derive(Debug, Clone)]
struct PendingParam {
    key: String,
    value: Value,
    only_if_absent: bool,
}

/// The state shared by the node's threads.
pub(crate) struct Inner {
    pub(crate) names: Names,
    pub(crate) master: MasterClient,
    pub(crate) host: String,
    pub(crate) tcpros_port: u16,
    options: NodeOptions,
    pubs: Mutex<BTreeMap<String, Arc<PubTopic>>>,
    subs: Mutex<BTreeMap<String, Arc<SubTopic>>>,
    services: Mutex<BTreeMap<String, Arc<SrvEntry>>>,
    pub(crate) service_connections: AtomicUsize,
    /// The refusal and closure counters of the XML-RPC and TCPROS servers.
    pub(crate) server_stats: Arc<ServerStats>,
    params: Mutex<Vec<PendingParam>>,
    /// Parameters offered with [`Node::set_param_if_absent`]: defaults, offered again (under
    /// the same rule) on every registration, because a restarted master's parameter server is
    /// empty and a lab's tools (rviz, robot_state_publisher) need them there.
    defaults: Mutex<Vec<PendingParam>>,
    pub(crate) stop: Arc<AtomicBool>,
    shutdown_requested: AtomicBool,
    /// Who asked for the shutdown over XML-RPC, and why (`rosnode kill`: "user request").
    shutdown_by: Mutex<Option<ShutdownRequest>>,
    master_up: AtomicBool,
    pub(crate) next_id: Arc<AtomicU32>,
    wake: (Mutex<bool>, std::sync::Condvar),
}

impl Inner {
    pub(crate) fn publications(&self) -> Vec<Arc<PubTopic>> {
        lock(&self.pubs).values().cloned().collect()
    }
    pub(crate) fn subscriptions(&self) -> Vec<Arc<SubTopic>> {
        lock(&self.subs).values().cloned().collect()
    }
    pub(crate) fn publication(&self, topic: &str) -> Option<Arc<PubTopic>> {
        lock(&self.pubs).get(topic).cloned()
    }
    pub(crate) fn subscription(&self, topic: &str) -> Option<Arc<SubTopic>> {
        lock(&self.subs).get(topic).cloned()
    }
    pub(crate) fn services(&self) -> Vec<Arc<SrvEntry>> {
        lock(&self.services).values().cloned().collect()
    }
    pub(crate) fn service(&self, name: &str) -> Option<Arc<SrvEntry>> {
        lock(&self.services).get(name).cloned()
    }
    /// The `rosrpc://host:port` URI of our services (the TCPROS port).
    pub(crate) fn rosrpc_uri(&self) -> String {
        let host = if self.host.contains(':') {
            format!("[{}]", self.host)
        } else {
            self.host.clone()
        };
        format!("rosrpc://{host}:{}", self.tcpros_port)
    }
    pub(crate) fn link_context(&self) -> LinkContext {
        LinkContext {
            caller_id: self.names.node_name().to_string(),
            stop: Arc::clone(&self.stop),
            next_id: Arc::clone(&self.next_id),
        }
    }
    pub(crate) fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
    pub(crate) fn request_shutdown(&self, caller: &str, reason: &str) {
        lock(&self.shutdown_by).get_or_insert_with(|| ShutdownRequest {
            caller: caller.to_string(),
            reason: reason.to_string(),
        });
        self.shutdown_requested.store(true, Ordering::Relaxed);
        self.wake_registrar();
    }
    fn wake_registrar(&self) {
        *lock(&self.wake.0) = true;
        self.wake.1.notify_all();
    }
    fn sleep_registrar(&self, timeout: Duration) {
        let guard = lock(&self.wake.0);
        let (mut woken, _) = self
            .wake
            .1
            .wait_timeout_while(guard, timeout, |w| !*w)
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        *woken = false;
    }

    /// One registrar pass: probe the master, (re)register what is not registered, write
    /// pending parameters. Returns the master's pid when it answered.
    fn registrar_pass(&self, last_pid: &mut Option<i32>) {
        let pid = match self.master.get_pid() {
            Ok(pid) => pid,
            Err(e) => {
                if self.master_up.swap(false, Ordering::Relaxed) {
                    tracing::warn!(master = %self.master.uri, "ROS master lost ({e}); control goes on, retrying");
                }
                return;
            }
        };
        if *last_pid != Some(pid) {
            if last_pid.is_some() {
                tracing::warn!("ROS master restarted; registering again");
            }
            for t in self.publications() {
                t.registered.store(false, Ordering::Relaxed);
            }
            for t in self.subscriptions() {
                t.registered.store(false, Ordering::Relaxed);
            }
            for s in self.services() {
                s.registered.store(false, Ordering::Relaxed);
            }
            if last_pid.is_some() {
                self.requeue_defaults();
            }
            *last_pid = Some(pid);
        }
        if !self.master_up.swap(true, Ordering::Relaxed) {
            tracing::info!(master = %self.master.uri, node = self.names.node_name(), "ROS master up");
        }
        for t in self.publications() {
            if !t.registered.load(Ordering::Relaxed) {
                match self.master.register_publisher(&t.name, t.msg_type) {
                    Ok(_) => t.registered.store(true, Ordering::Relaxed),
                    Err(e) => tracing::warn!(topic = %t.name, "registerPublisher: {e}"),
                }
            }
        }
        for t in self.subscriptions() {
            if !t.registered.load(Ordering::Relaxed) {
                match self.master.register_subscriber(&t.name, t.msg_type) {
                    Ok(uris) => {
                        t.registered.store(true, Ordering::Relaxed);
                        t.reconcile(&uris, &self.link_context());
                    }
                    Err(e) => tracing::warn!(topic = %t.name, "registerSubscriber: {e}"),
                }
            }
        }
        for s in self.services() {
            if !s.registered.load(Ordering::Relaxed) {
                match self.master.register_service(&s.name, &self.rosrpc_uri()) {
                    Ok(()) => s.registered.store(true, Ordering::Relaxed),
                    Err(e) => tracing::warn!(service = %s.name, "registerService: {e}"),
                }
            }
        }
        let pending: Vec<PendingParam> = std::mem::take(&mut *lock(&self.params));
        let mut failed = Vec::new();
        for p in pending {
            let result = if p.only_if_absent {
                match self.master.has_param(&p.key) {
                    Ok(true) => Ok(()),
                    Ok(false) => self.master.set_param(&p.key, p.value.clone()),
                    Err(e) => Err(e),
                }
            } else {
                self.master.set_param(&p.key, p.value.clone())
            };
            if let Err(e) = result {
                tracing::warn!(key = %p.key, "setParam: {e}");
                failed.push(p);
            }
        }
        lock(&self.params).extend(failed);
    }

    /// Queues every default again, still only-if-absent: written into a new master's empty
    /// parameter server, left alone where the lab has already set its own.
    fn requeue_defaults(&self) {
        let defaults = lock(&self.defaults).clone();
        let mut params = lock(&self.params);
        for d in defaults {
            push_bounded(&mut params, d);
        }
    }

    fn unregister_all(&self) {
        if !self.master_up.load(Ordering::Relaxed) {
            return;
        }
        for t in self.publications() {
            if t.registered.swap(false, Ordering::Relaxed) {
                let _ = self.master.unregister_publisher(&t.name);
            }
        }
        for t in self.subscriptions() {
            if t.registered.swap(false, Ordering::Relaxed) {
                let _ = self.master.unregister_subscriber(&t.name);
            }
        }
        for s in self.services() {
            if s.registered.swap(false, Ordering::Relaxed) {
                let _ = self.master.unregister_service(&s.name, &self.rosrpc_uri());
            }
        }
    }
}

/// Adds `param` to a parameter list, replacing an entry of the same key and dropping the
/// oldest beyond [`MAX_PENDING_PARAMS`] (a misbehaving caller cannot grow it without bound).
fn push_bounded(params: &mut Vec<PendingParam>, param: PendingParam) {
    params.retain(|p| p.key != param.key);
    if params.len() >= MAX_PENDING_PARAMS {
        params.remove(0);
    }
    params.push(param);
}

fn registrar(inner: &Inner) {
    let mut last_pid = None;
    while !inner.stopped() && !inner.shutdown_requested.load(Ordering::Relaxed) {
        inner.registrar_pass(&mut last_pid);
        inner.sleep_registrar(MASTER_RETRY);
    }
    if inner.shutdown_requested.load(Ordering::Relaxed) {
        inner.unregister_all();
    }
}

/// A running ROS 1 node. Dropping it shuts it down.
pub struct Node {
    inner: Arc<Inner>,
    threads: Vec<JoinHandle<()>>,
    xmlrpc_uri: String,
    rosout: Option<Publisher<rosgraph_msgs::Log>>,
    log_seq: AtomicU32,
}

impl std::fmt::Debug for Node {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Node({} at {})", self.name(), self.xmlrpc_uri)
    }
}

fn bind_address(options: &NodeOptions) -> std::io::Result<IpAddr> {
    if let Some(ip) = options.bind_ip {
        return Ok(ip);
    }
    if let Ok(ip) = options.advertised_host.parse::<IpAddr>() {
        return Ok(ip);
    }
    (options.advertised_host.as_str(), 0)
        .to_socket_addrs()?
        .next()
        .map(|a| a.ip())
        .ok_or_else(|| std::io::Error::other(format!("cannot resolve {}", options.advertised_host)))
}

impl Node {
    /// Starts the node's servers and registrar. Succeeds with the master absent.
    pub fn start(options: NodeOptions) -> Result<Self, NodeError> {
        let names = Names::new(&options.namespace, &options.name, &options.remaps)?;
        let ip = bind_address(&options)?;
        let xml_listener = TcpListener::bind(SocketAddr::new(ip, 0))?;
        let tcp_listener = TcpListener::bind(SocketAddr::new(ip, 0))?;
        xml_listener.set_nonblocking(true)?;
        tcp_listener.set_nonblocking(true)?;
        let host = options.advertised_host.clone();
        let host_in_uri = if host.contains(':') {
            format!("[{host}]")
        } else {
            host.clone()
        };
        let xmlrpc_uri = format!(
            "http://{host_in_uri}:{}/",
            xml_listener.local_addr()?.port()
        );
        let master_uri = if options.master_uri.ends_with('/') {
            options.master_uri.clone()
        } else {
            format!("{}/", options.master_uri)
        };
        let inner = Arc::new(Inner {
            master: MasterClient {
                uri: master_uri,
                caller_id: names.node_name().to_string(),
                caller_api: xmlrpc_uri.clone(),
            },
            names,
            host,
            tcpros_port: tcp_listener.local_addr()?.port(),
            options: options.clone(),
            pubs: Mutex::new(BTreeMap::new()),
            subs: Mutex::new(BTreeMap::new()),
            services: Mutex::new(BTreeMap::new()),
            service_connections: AtomicUsize::new(0),
            server_stats: Arc::default(),
            params: Mutex::new(Vec::new()),
            defaults: Mutex::new(Vec::new()),
            stop: Arc::new(AtomicBool::new(false)),
            shutdown_requested: AtomicBool::new(false),
            shutdown_by: Mutex::new(None),
            master_up: AtomicBool::new(false),
            next_id: Arc::new(AtomicU32::new(1)),
            wake: (Mutex::new(false), std::sync::Condvar::new()),
        });
        let mut threads = Vec::new();
        let i = Arc::clone(&inner);
        threads.push(
            std::thread::Builder::new()
                .name("ros1-xmlrpc-accept".into())
                .spawn(move || slave::serve(xml_listener, i))?,
        );
        let i = Arc::clone(&inner);
        threads.push(
            std::thread::Builder::new()
                .name("ros1-tcpros-accept".into())
                .spawn(move || super::tcpros::serve(tcp_listener, i))?,
        );
        let i = Arc::clone(&inner);
        threads.push(
            std::thread::Builder::new()
                .name("ros1-registrar".into())
                .spawn(move || registrar(&i))?,
        );
        let mut node = Self {
            inner,
            threads,
            xmlrpc_uri,
            rosout: None,
            log_seq: AtomicU32::new(0),
        };
        if options.rosout {
            node.rosout = Some(node.advertise::<rosgraph_msgs::Log>("/rosout", false)?);
        }
        Ok(node)
    }

    /// Advertises `topic` (resolved and remapped). Advertising the same topic again returns
    /// another handle to the same publisher.
    pub fn advertise<M: RosMessage>(
        &self,
        topic: &str,
        latched: bool,
    ) -> Result<Publisher<M>, NodeError> {
        let name = self.inner.names.resolve(topic)?;
        let mut pubs = lock(&self.inner.pubs);
        if let Some(existing) = pubs.get(&name) {
            if existing.msg_type != M::TYPE {
                return Err(NodeError::TypeClash {
                    topic: name,
                    existing: existing.msg_type.into(),
                });
            }
            return Ok(Publisher {
                topic: Arc::clone(existing),
                _type: PhantomData,
            });
        }
        let topic = Arc::new(PubTopic::new::<M>(
            name.clone(),
            latched,
            self.inner.options.publisher_queue,
        ));
        pubs.insert(name, Arc::clone(&topic));
        drop(pubs);
        self.inner.wake_registrar();
        Ok(Publisher {
            topic,
            _type: PhantomData,
        })
    }

    /// Subscribes to `topic` with a receive queue of `capacity` messages (drop-oldest).
    pub fn subscribe<M: RosMessage>(
        &self,
        topic: &str,
        capacity: usize,
    ) -> Result<Subscriber<M>, NodeError> {
        let name = self.inner.names.resolve(topic)?;
        let mut subs = lock(&self.inner.subs);
        if let Some(existing) = subs.get(&name) {
            if existing.msg_type != M::TYPE {
                return Err(NodeError::TypeClash {
                    topic: name,
                    existing: existing.msg_type.into(),
                });
            }
            return Ok(Subscriber {
                topic: Arc::clone(existing),
                _type: PhantomData,
            });
        }
        let topic = Arc::new(SubTopic::new::<M>(
            name.clone(),
            capacity,
            self.inner.options.max_message_len,
        ));
        subs.insert(name, Arc::clone(&topic));
        drop(subs);
        self.inner.wake_registrar();
        Ok(Subscriber {
            topic,
            _type: PhantomData,
        })
    }

    /// Advertises the service `name` (resolved and remapped; `~stop` is `/<node>/stop`) of type
    /// `S`: registered with the master now or as soon as it appears, and again after it
    /// restarts. `handler` runs on the calling client's connection thread (it may block
    /// briefly, e.g. waiting for the control loop); an `Err` text reaches the client as the
    /// service error (`rosservice call` prints it). Advertising a name again replaces its
    /// handler.
    pub fn advertise_service<S: RosService>(
        &self,
        name: &str,
        handler: impl Fn(S::Request) -> Result<S::Response, String> + Send + Sync + 'static,
    ) -> Result<(), NodeError> {
        let name = self.inner.names.resolve(name)?;
        let entry = Arc::new(SrvEntry::new::<S>(name.clone(), handler));
        lock(&self.inner.services).insert(name, entry);
        self.inner.wake_registrar();
        Ok(())
    }

    /// The refusal and closure counters of the node's XML-RPC and TCPROS servers (shared:
    /// read them at any time, e.g. for `/diagnostics`).
    pub fn server_stats(&self) -> Arc<ServerStats> {
        Arc::clone(&self.inner.server_stats)
    }

    /// Calls answered so far by the service `name` (resolved), `None` when not advertised.
    pub fn service_calls(&self, name: &str) -> Option<usize> {
        let name = self.inner.names.resolve(name).ok()?;
        self.inner.service(&name).map(|s| s.calls())
    }

    /// Sets a parameter now if the master is up, else as soon as it appears. Written once: a
    /// restarted master does not get it again (use [`Node::set_param_if_absent`] for that).
    pub fn set_param(&self, key: &str, value: Value) -> Result<(), NodeError> {
        self.queue_param(key, value, false)
    }

    /// Sets a parameter unless it already exists (e.g. `robot_description` from our URDF
    /// when the lab did not load one), now or as soon as the master appears, and again under
    /// the same rule on every re-registration with a restarted master (whose parameter server
    /// starts empty). A lab's own value is never overwritten.
    pub fn set_param_if_absent(&self, key: &str, value: Value) -> Result<(), NodeError> {
        self.queue_param(key, value, true)
    }

    fn queue_param(&self, key: &str, value: Value, only_if_absent: bool) -> Result<(), NodeError> {
        let key = self.inner.names.resolve(key)?;
        let param = PendingParam {
            key,
            value,
            only_if_absent,
        };
        {
            // A later set_param of the same key replaces the default: it is no longer ours to
            // offer again.
            let mut defaults = lock(&self.inner.defaults);
            defaults.retain(|p| p.key != param.key);
            if only_if_absent {
                push_bounded(&mut defaults, param.clone());
            }
        }
        push_bounded(&mut lock(&self.inner.params), param);
        self.inner.wake_registrar();
        Ok(())
    }

    /// Reads a parameter from the master now (blocking up to the master timeout).
    pub fn get_param(&self, key: &str) -> Result<Option<Value>, NodeError> {
        let key = self.inner.names.resolve(key)?;
        Ok(self.inner.master.get_param(&key)?)
    }

    /// Looks a node's XML-RPC URI up on the master.
    pub fn lookup_node(&self, node: &str) -> Result<String, NodeError> {
        let node = self.inner.names.resolve(node)?;
        Ok(self.inner.master.lookup_node(&node)?)
    }

    /// Resolves a name against this node's namespace and remappings.
    pub fn resolve(&self, name: &str) -> Result<String, NodeError> {
        Ok(self.inner.names.resolve(name)?)
    }

    /// The node's resolved name.
    pub fn name(&self) -> &str {
        self.inner.names.node_name()
    }

    /// The node's XML-RPC URI, as registered with the master.
    pub fn uri(&self) -> &str {
        &self.xmlrpc_uri
    }

    /// The `rosrpc://host:port` URI of this node's services (its TCPROS port).
    pub fn rosrpc_uri(&self) -> String {
        self.inner.rosrpc_uri()
    }

    /// The master's URI this node talks to (after `ROS_MASTER_URI` and `__master:=`).
    pub fn master_uri(&self) -> &str {
        &self.inner.master.uri
    }

    /// Whether the master answered the last probe.
    pub fn master_connected(&self) -> bool {
        self.inner.master_up.load(Ordering::Relaxed)
    }

    /// Whether every advertised and subscribed topic and every service is registered with
    /// the master.
    pub fn registered(&self) -> bool {
        self.master_connected()
            && self
                .inner
                .publications()
                .iter()
                .all(|t| t.registered.load(Ordering::Relaxed))
            && self
                .inner
                .subscriptions()
                .iter()
                .all(|t| t.registered.load(Ordering::Relaxed))
            && self
                .inner
                .services()
                .iter()
                .all(|s| s.registered.load(Ordering::Relaxed))
    }

    /// Whether the master or a tool (`rosnode kill`) asked this node to shut down; the
    /// registrations are already withdrawn then, and the program should exit.
    pub fn shutdown_requested(&self) -> bool {
        self.inner.shutdown_requested.load(Ordering::Relaxed)
    }

    /// Who asked for the shutdown over the slave API and why (`rosnode kill`: caller
    /// `/rosnode`, reason "user request"; a master replacing us under the same name), once
    /// asked.
    pub fn shutdown_request(&self) -> Option<ShutdownRequest> {
        lock(&self.inner.shutdown_by).clone()
    }

    /// Wall-clock ROS time.
    pub fn now(&self) -> Time {
        let since = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Time {
            sec: since.as_secs() as u32,
            nsec: since.subsec_nanos(),
        }
    }

    /// Publishes a log line on `/rosout` (levels: [`rosgraph_msgs::Log::INFO`] etc.).
    pub fn log(&self, level: i8, text: &str) {
        self.log_record(&super::rosout::LogRecord {
            level,
            msg: text.to_string(),
            file: String::new(),
            function: String::new(),
            line: 0,
        });
    }

    /// Publishes a log record on `/rosout` with its call site ([`super::rosout`] forwards
    /// serocs' `tracing` events through here).
    pub fn log_record(&self, record: &super::rosout::LogRecord) {
        let Some(rosout) = &self.rosout else { return };
        let topics = self
            .inner
            .publications()
            .iter()
            .map(|t| t.name.clone())
            .collect();
        rosout.publish(&rosgraph_msgs::Log {
            header: std_msgs::Header {
                seq: self.log_seq.fetch_add(1, Ordering::Relaxed),
                stamp: self.now(),
                frame_id: String::new(),
            },
            level: record.level,
            name: self.name().to_string(),
            msg: record.msg.clone(),
            file: record.file.clone(),
            function: record.function.clone(),
            line: record.line,
            topics,
        });
    }

    /// Unregisters everything from the master (when reachable), closes every connection and
    /// joins the node's threads. Bounded by the master timeout.
    pub fn shutdown(mut self) {
        self.stop_now();
    }

    fn stop_now(&mut self) {
        if self.threads.is_empty() {
            return;
        }
        self.inner.shutdown_requested.store(true, Ordering::Relaxed);
        self.inner.stop.store(true, Ordering::Relaxed);
        self.inner.wake_registrar();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        self.inner.unregister_all();
        for t in self.inner.publications() {
            t.close_all();
        }
        for t in self.inner.subscriptions() {
            t.close_all();
        }
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        self.stop_now();
    }
}

/// The unspecified IPv4 address, for `NodeOptions::bind_ip` when a lab wants every interface.
pub const BIND_ANY: IpAddr = IpAddr::V4(Ipv4Addr::UNSPECIFIED);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binds_the_advertised_address_not_every_interface() {
        let mut o = NodeOptions::loopback("http://127.0.0.1:1/", "n");
        assert_eq!(bind_address(&o).unwrap(), IpAddr::V4(Ipv4Addr::LOCALHOST));
        o.advertised_host = "localhost".into();
        assert!(bind_address(&o).unwrap().is_loopback());
        o.bind_ip = Some(BIND_ANY);
        assert_eq!(bind_address(&o).unwrap(), BIND_ANY);
    }

    #[test]
    fn options_follow_ros_arguments() {
        let args = [
            "serocs",
            "__name:=cell2",
            "__ns:=/lab",
            "__master:=http://m:1",
            "__ip:=10.0.0.5",
            "a:=b",
        ];
        let o = NodeOptions::from_env("serocs", &args);
        assert_eq!(o.name, "cell2");
        assert_eq!(o.namespace, "/lab");
        assert_eq!(o.master_uri, "http://m:1");
        assert_eq!(o.advertised_host, "10.0.0.5");
        assert_eq!(o.remaps, vec![("a".to_string(), "b".to_string())]);
    }
}
