//! The master and parameter-server client (wiki.ros.org/ROS/Master_API, notes §3-4): the
//! calls serocs makes, typed. Each call is one bounded-time XML-RPC request.

use super::rpc::{self, RpcError};
use super::xmlrpc::Value;
use std::time::Duration;

/// How long one master call may take before the master counts as absent.
pub const MASTER_TIMEOUT: Duration = Duration::from_secs(2);

/// A client of one master, calling as one node.
#[derive(Debug, Clone)]
pub struct MasterClient {
    /// `http://host:port/` of the master.
    pub uri: String,
    /// The caller's resolved node name.
    pub caller_id: String,
    /// The caller's own XML-RPC URI.
    pub caller_api: String,
}

fn uri_list(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap_or_default()
        .iter()
        .filter_map(|u| u.as_str().map(str::to_string))
        .collect()
}

impl MasterClient {
    fn call(&self, method: &str, mut args: Vec<Value>) -> Result<Value, RpcError> {
        args.insert(0, Value::str(&self.caller_id));
        rpc::call(&self.uri, method, &args, MASTER_TIMEOUT)
    }

    /// `registerPublisher`; returns the current subscribers' XML-RPC URIs.
    pub fn register_publisher(&self, topic: &str, msg_type: &str) -> Result<Vec<String>, RpcError> {
        let v = self.call(
            "registerPublisher",
            vec![
                Value::str(topic),
                Value::str(msg_type),
                Value::str(&self.caller_api),
            ],
        )?;
        Ok(uri_list(&v))
    }

    /// `unregisterPublisher`.
    pub fn unregister_publisher(&self, topic: &str) -> Result<(), RpcError> {
        self.call(
            "unregisterPublisher",
            vec![Value::str(topic), Value::str(&self.caller_api)],
        )
        .map(drop)
    }

    /// `registerSubscriber`; returns the current publishers' XML-RPC URIs.
    pub fn register_subscriber(
        &self,
        topic: &str,
        msg_type: &str,
    ) -> Result<Vec<String>, RpcError> {
        let v = self.call(
            "registerSubscriber",
            vec![
                Value::str(topic),
                Value::str(msg_type),
                Value::str(&self.caller_api),
            ],
        )?;
        Ok(uri_list(&v))
    }

    /// `unregisterSubscriber`.
    pub fn unregister_subscriber(&self, topic: &str) -> Result<(), RpcError> {
        self.call(
            "unregisterSubscriber",
            vec![Value::str(topic), Value::str(&self.caller_api)],
        )
        .map(drop)
    }

    /// `registerService`: `service_api` is our `rosrpc://host:port`.
    pub fn register_service(&self, service: &str, service_api: &str) -> Result<(), RpcError> {
        self.call(
            "registerService",
            vec![
                Value::str(service),
                Value::str(service_api),
                Value::str(&self.caller_api),
            ],
        )
        .map(drop)
    }

    /// `unregisterService`.
    pub fn unregister_service(&self, service: &str, service_api: &str) -> Result<(), RpcError> {
        self.call(
            "unregisterService",
            vec![Value::str(service), Value::str(service_api)],
        )
        .map(drop)
    }

    /// `lookupService`: the `rosrpc://` URI of a service's provider.
    pub fn lookup_service(&self, service: &str) -> Result<String, RpcError> {
        let v = self.call("lookupService", vec![Value::str(service)])?;
        Ok(v.as_str().unwrap_or_default().to_string())
    }

    /// `lookupNode`: a node's XML-RPC URI.
    pub fn lookup_node(&self, node: &str) -> Result<String, RpcError> {
        let v = self.call("lookupNode", vec![Value::str(node)])?;
        Ok(v.as_str().unwrap_or_default().to_string())
    }

    /// `getPid` of the master: the liveness probe (a new pid means a restarted master).
    pub fn get_pid(&self) -> Result<i32, RpcError> {
        let v = self.call("getPid", vec![])?;
        Ok(v.as_int().unwrap_or(0))
    }

    /// `setParam`.
    pub fn set_param(&self, key: &str, value: Value) -> Result<(), RpcError> {
        self.call("setParam", vec![Value::str(key), value])
            .map(drop)
    }

    /// `getParam`; `Ok(None)` when the key is not set.
    pub fn get_param(&self, key: &str) -> Result<Option<Value>, RpcError> {
        match self.call("getParam", vec![Value::str(key)]) {
            Ok(v) => Ok(Some(v)),
            Err(RpcError::Ros { code: -1, .. }) => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// `getParamNames`: every key set on the parameter server (leaves, global names).
    pub fn get_param_names(&self) -> Result<Vec<String>, RpcError> {
        let v = self.call("getParamNames", vec![])?;
        Ok(uri_list(&v))
    }

    /// `hasParam`.
    pub fn has_param(&self, key: &str) -> Result<bool, RpcError> {
        let v = self.call("hasParam", vec![Value::str(key)])?;
        Ok(matches!(v, Value::Bool(true)) || v.as_int() == Some(1))
    }
}
