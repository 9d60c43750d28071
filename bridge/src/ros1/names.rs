//! ROS graph names, remapping and the environment (wiki.ros.org/Names,
//! /Remapping%20Arguments, notes §11): resolving relative, global and `~private` names
//! against the node's namespace, exact-match `from:=to` remapping, the `__name`, `__ns`,
//! `__master`, `__ip`, `__hostname` special keys, and the address a node advertises.

use std::collections::BTreeMap;

/// Why a name was rejected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    /// Empty, or a character outside `[A-Za-z0-9_/~]`, or a segment starting with a digit.
    #[error("invalid ROS name {0:?}")]
    Invalid(String),
}

/// Checks a graph name: segments of `[A-Za-z_][A-Za-z0-9_]*`, separated by `/`, optional
/// leading `/` or `~`.
pub fn validate(name: &str) -> Result<(), NameError> {
    let body = name
        .strip_prefix('/')
        .or_else(|| name.strip_prefix('~'))
        .unwrap_or(name);
    let ok = !name.is_empty()
        && body.split('/').all(|seg| {
            seg.is_empty()
                || (seg
                    .chars()
                    .next()
                    .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                    && seg.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
        })
        && !body.contains("//");
    if ok {
        Ok(())
    } else {
        Err(NameError::Invalid(name.into()))
    }
}

/// Joins namespace and name without doubled slashes; the result is global.
fn join(ns: &str, name: &str) -> String {
    let ns = ns.trim_end_matches('/');
    let out = format!("{ns}/{name}");
    if out.starts_with('/') {
        out
    } else {
        format!("/{out}")
    }
}

/// A node's naming context: its namespace, full name and remappings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Names {
    namespace: String,
    node: String,
    remaps: BTreeMap<String, String>,
}

impl Names {
    /// A context for node `name` in namespace `namespace` (both may be relative/empty).
    /// `remaps` are `(from, to)` pairs, resolved here like any other name.
    pub fn new(
        namespace: &str,
        name: &str,
        remaps: &[(String, String)],
    ) -> Result<Self, NameError> {
        let namespace = if namespace.is_empty() || namespace == "/" {
            "/".to_string()
        } else {
            validate(namespace)?;
            join("/", namespace.trim_start_matches('/'))
                .trim_end_matches('/')
                .to_string()
        };
        validate(name)?;
        let node = if name.starts_with('/') {
            name.to_string()
        } else {
            join(&namespace, name)
        };
        let mut names = Self {
            namespace,
            node,
            remaps: BTreeMap::new(),
        };
        for (from, to) in remaps {
            let from = names.resolve_unmapped(from)?;
            let to = names.resolve_unmapped(to)?;
            names.remaps.insert(from, to);
        }
        Ok(names)
    }

    /// The node's fully resolved name, e.g. `/serocs`.
    pub fn node_name(&self) -> &str {
        &self.node
    }

    /// The node's namespace, `/` at the root.
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    fn resolve_unmapped(&self, name: &str) -> Result<String, NameError> {
        validate(name)?;
        Ok(if name.starts_with('/') {
            name.to_string()
        } else if let Some(private) = name.strip_prefix('~') {
            join(&self.node, private.trim_start_matches('/'))
        } else {
            join(&self.namespace, name)
        })
    }

    /// Resolves a topic/param name and applies remapping (exact match after resolution).
    pub fn resolve(&self, name: &str) -> Result<String, NameError> {
        let resolved = self.resolve_unmapped(name)?;
        Ok(self.remaps.get(&resolved).cloned().unwrap_or(resolved))
    }
}

/// Command-line ROS arguments split from the rest.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RosArgs {
    /// `__name:=`.
    pub name: Option<String>,
    /// `__ns:=`.
    pub namespace: Option<String>,
    /// `__master:=`.
    pub master_uri: Option<String>,
    /// `__ip:=` or `__hostname:=`.
    pub host: Option<String>,
    /// `from:=to` pairs in order.
    pub remaps: Vec<(String, String)>,
    /// `_param:=value` private parameters.
    pub params: Vec<(String, String)>,
    /// Arguments that were not ROS arguments.
    pub rest: Vec<String>,
}

/// Splits `args` into ROS arguments (anything with `:=`) and the rest.
pub fn parse_args<S: AsRef<str>>(args: &[S]) -> RosArgs {
    let mut out = RosArgs::default();
    for arg in args {
        let arg = arg.as_ref();
        let Some((k, v)) = arg.split_once(":=") else {
            out.rest.push(arg.to_string());
            continue;
        };
        match k {
            "__name" => out.name = Some(v.into()),
            "__ns" => out.namespace = Some(v.into()),
            "__master" => out.master_uri = Some(v.into()),
            "__ip" | "__hostname" => out.host = Some(v.into()),
            "__log" | "__tcpros_server_port" => {}
            _ if k.starts_with("__") => {}
            _ if k.starts_with('_') => out.params.push((k[1..].into(), v.into())),
            _ => out.remaps.push((k.into(), v.into())),
        }
    }
    out
}

/// The host a node advertises, roscpp's order: `ROS_HOSTNAME`, `ROS_IP`, else 127.0.0.1
/// (serocs never guesses a public interface: a lab sets `ROS_IP` or `ROS_HOSTNAME`).
pub fn advertised_host(ros_hostname: Option<&str>, ros_ip: Option<&str>) -> String {
    ros_hostname
        .filter(|s| !s.is_empty())
        .or(ros_ip.filter(|s| !s.is_empty()))
        .unwrap_or("127.0.0.1")
        .to_string()
}

/// A tf frame id as tf2 stores it: without a leading slash.
pub fn frame_id(frame: &str) -> &str {
    frame.trim_start_matches('/')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolves_like_the_ros_wiki_table() {
        // wiki.ros.org/Names: node /wg/node1.
        let n = Names::new("/wg", "node1", &[]).unwrap();
        assert_eq!(n.node_name(), "/wg/node1");
        assert_eq!(n.resolve("bar").unwrap(), "/wg/bar");
        assert_eq!(n.resolve("/bar").unwrap(), "/bar");
        assert_eq!(n.resolve("~bar").unwrap(), "/wg/node1/bar");
        let root = Names::new("", "serocs", &[]).unwrap();
        assert_eq!(root.resolve("joint_states").unwrap(), "/joint_states");
        assert_eq!(root.resolve("~wrist").unwrap(), "/serocs/wrist");
    }

    #[test]
    fn remapping_is_exact_after_resolution() {
        let remaps = vec![(
            "human/wrist".to_string(),
            "/skeleton/right_wrist".to_string(),
        )];
        let n = Names::new("/lab", "serocs", &remaps).unwrap();
        assert_eq!(n.resolve("human/wrist").unwrap(), "/skeleton/right_wrist");
        assert_eq!(
            n.resolve("/lab/human/wrist").unwrap(),
            "/skeleton/right_wrist"
        );
        assert_eq!(n.resolve("human/wrist2").unwrap(), "/lab/human/wrist2");
    }

    #[test]
    fn parses_special_keys_remaps_and_params() {
        let a = parse_args(&[
            "run",
            "__name:=cell2",
            "__ns:=/lab",
            "a:=b",
            "_rate:=50",
            "__log:=x",
        ]);
        assert_eq!(a.name.as_deref(), Some("cell2"));
        assert_eq!(a.namespace.as_deref(), Some("/lab"));
        assert_eq!(a.remaps, vec![("a".into(), "b".into())]);
        assert_eq!(a.params, vec![("rate".into(), "50".into())]);
        assert_eq!(a.rest, vec!["run".to_string()]);
    }

    #[test]
    fn invalid_names_are_rejected() {
        for bad in ["", "1abc", "a b", "a//b", "a-b"] {
            assert!(validate(bad).is_err(), "{bad}");
        }
        assert_eq!(frame_id("/world"), "world");
        assert_eq!(advertised_host(None, Some("10.0.0.2")), "10.0.0.2");
        assert_eq!(advertised_host(Some("lab-pc"), Some("10.0.0.2")), "lab-pc");
    }
}
