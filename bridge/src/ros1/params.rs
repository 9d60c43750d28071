//! The node's `~` private parameters as configuration keys, so a lab configures serocs the
//! way it configures any ROS node: `<param name="ssa/d_min" value="0.2"/>` inside the launch
//! file's `<node>` (roslaunch writes it to the parameter server as `/<ns>/<node>/ssa/d_min`
//! before it starts the node), `rosparam set /serocs/ssa/d_min 0.2`, or the
//! `_ssa/d_min:=0.2` command-line argument all set the configuration key `ssa.d_min`
//! (wiki.ros.org/Parameter%20Server, /roslaunch/XML/param, /Remapping%20Arguments).
//!
//! * The key is the parameter's name below the node's private namespace with `/` turned into
//!   `.`; a private parameter that names no configuration key is an error naming it, as is a
//!   value of the wrong type (the configuration schema decides, as for `--set`).
//! * Values keep their XML-RPC type: an int, a double, a boolean, a string or an array of
//!   them. An int where the key takes a number with a fraction is taken as that number
//!   (roscpp's `getParam(key, double&)` does the same), so `value="1"` works for `ssa.d_min`.
//! * Precedence: the configuration file, then the parameter server's `~` parameters, then the
//!   `_key:=value` arguments, then `--set` (the most explicit, typed by whoever starts serocs).
//!
//! The mapping ([`config_key`], [`toml_literals`], [`apply`]) is pure; [`fetch`] is the thin
//! transport that reads the parameters from the master before the node starts.

use super::master::MasterClient;
use super::rpc::RpcError;
use super::xmlrpc::Value;
use crate::config::{ConfigError, RunConfig};

/// Most private parameters read (a parameter server holding more under the node's name is
/// refused, not read into an unbounded list).
pub const MAX_PRIVATE_PARAMS: usize = 256;

/// Where a private parameter's value came from, for the messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamOrigin {
    /// The parameter server (`<param>`, `rosparam`).
    Server,
    /// A `_key:=value` command-line argument.
    Argument,
}

/// One private parameter: its resolved name, the configuration key it sets, and its value as
/// the TOML text(s) to try, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct PrivateParam {
    /// The resolved parameter name, e.g. `/lab/serocs/ssa/d_min`.
    pub name: String,
    /// The configuration key, e.g. `ssa.d_min`.
    pub key: String,
    /// TOML readings of the value, tried in order ([`toml_literals`]).
    pub literals: Vec<String>,
    /// Server or command line.
    pub origin: ParamOrigin,
}

/// A private parameter that cannot be used; the message names the parameter and its key.
#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    /// The parameter server could not be read (the master answered, then failed).
    #[error("reading the ROS private parameters under {node}/ from {master}: {source}")]
    Master {
        /// The node's resolved name.
        node: String,
        /// The master's URI.
        master: String,
        /// The call's error.
        source: Box<RpcError>,
    },
    /// More than [`MAX_PRIVATE_PARAMS`] parameters under the node's name.
    #[error("more than {MAX_PRIVATE_PARAMS} ROS parameters under {0}/: refusing to read them")]
    TooMany(String),
    /// The value has no configuration reading (a struct, base64, a date).
    #[error("ROS parameter {name}: {what} is not a configuration value")]
    Unsupported {
        /// The parameter.
        name: String,
        /// The XML-RPC type it has.
        what: &'static str,
    },
    /// The configuration file or the `--set` flags (read again around the parameters).
    #[error(transparent)]
    File(Box<ConfigError>),
    /// The parameters make the configuration invalid (each problem names its key).
    #[error("with the ROS private parameters {names}: {source}")]
    Invalid {
        /// The parameters applied, in order.
        names: String,
        /// The problems.
        source: Box<ConfigError>,
    },
    /// The parameter names no key, or its value does not fit the key.
    #[error("ROS parameter {name} (configuration key {key}): {message}")]
    Config {
        /// The parameter (`_ssa/d_min:=` for an argument).
        name: String,
        /// The configuration key.
        key: String,
        /// What the configuration says, without the `--set` framing of its own messages.
        message: String,
    },
}

impl From<ConfigError> for ParamError {
    fn from(e: ConfigError) -> Self {
        ParamError::File(Box::new(e))
    }
}

/// The configuration key of private parameter `param` of node `node` (both resolved, global
/// names): `/serocs/ssa/d_min` → `ssa.d_min`; `None` when `param` is not below `node`.
pub fn config_key(node: &str, param: &str) -> Option<String> {
    let rest = param.strip_prefix(node)?.strip_prefix('/')?;
    (!rest.is_empty()).then(|| rest.trim_end_matches('/').replace('/', "."))
}

/// The TOML texts that read `value` as a configuration value, in the order to try them: an int
/// is also tried as the same number with a fraction (`1` → `1`, `1.0`), so it fits a float
/// key; strings are quoted, so `"0.2"` stays a string.
pub fn toml_literals(name: &str, value: &Value) -> Result<Vec<String>, ParamError> {
    let unsupported = |what| ParamError::Unsupported {
        name: name.to_string(),
        what,
    };
    Ok(match value {
        Value::Int(i) => vec![i.to_string(), format!("{i}.0")],
        Value::Double(d) => vec![float_literal(*d)],
        Value::Bool(b) => vec![b.to_string()],
        Value::Str(s) => vec![toml::Value::String(s.clone()).to_string()],
        Value::Array(items) => {
            // Each element's first reading, then (for ints) the all-float reading.
            let mut first = Vec::with_capacity(items.len());
            let mut floats = Vec::with_capacity(items.len());
            for item in items {
                let lits = toml_literals(name, item)?;
                floats.push(match item {
                    Value::Int(_) => lits[1].clone(),
                    _ => lits[0].clone(),
                });
                first.push(lits[0].clone());
            }
            let mut out = vec![format!("[{}]", first.join(", "))];
            let all_float = format!("[{}]", floats.join(", "));
            if all_float != out[0] {
                out.push(all_float);
            }
            out
        }
        Value::Struct(_) => return Err(unsupported("a struct")),
        Value::Base64(_) => return Err(unsupported("base64 data")),
        Value::DateTime(_) => return Err(unsupported("a date")),
    })
}

/// A double as TOML writes it: always with a fraction or exponent, `nan`/`inf` spelled as TOML
/// spells them.
fn float_literal(d: f64) -> String {
    if d.is_nan() {
        "nan".into()
    } else if d.is_infinite() {
        if d > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{d:?}")
    }
}

/// The `_key:=value` arguments (from [`super::names::parse_args`]) as private parameters of
/// `node`: the value is read as the configuration reads a `--set` value (TOML, else a string).
pub fn from_arguments(node: &str, args: &[(String, String)]) -> Vec<PrivateParam> {
    args.iter()
        .map(|(k, v)| PrivateParam {
            name: format!("_{k}:="),
            key: config_key(node, &format!("{node}/{}", k.trim_start_matches('/')))
                .unwrap_or_default(),
            literals: vec![v.clone()],
            origin: ParamOrigin::Argument,
        })
        .collect()
}

/// Sets each parameter's key in `cfg`, in order (the first reading that fits the key's type),
/// then validates the result: a parameter that names no key or whose value fits no reading
/// is the error, naming it; so is a configuration the parameters make invalid (the message
/// lists them and each problem names its key). `cfg` is unchanged on error.
pub fn apply(cfg: &mut RunConfig, params: &[PrivateParam]) -> Result<(), ParamError> {
    let mut out = cfg.clone();
    for p in params {
        let mut first_error = None;
        let applied = p
            .literals
            .iter()
            .any(|literal| match out.apply_override(&p.key, literal) {
                Ok(()) => true,
                Err(e) => {
                    first_error.get_or_insert(e);
                    false
                }
            });
        if !applied {
            return Err(ParamError::Config {
                name: p.name.clone(),
                key: p.key.clone(),
                message: match first_error {
                    Some(
                        ConfigError::BadOverride { message, .. }
                        | ConfigError::Parse { message, .. },
                    ) => message,
                    Some(other) => other.to_string(),
                    None => "no value".into(),
                },
            });
        }
    }
    out.validate().map_err(|source| ParamError::Invalid {
        source: Box::new(source),
        names: params
            .iter()
            .map(|p| p.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
    })?;
    *cfg = out;
    Ok(())
}

/// The `key=value` flags that set `params` as `--set` would, for [`RunConfig::from_sources`]
/// (file, then these, then the user's own `--set`): each parameter with the first reading
/// that fits its key, as [`apply`] takes it.
pub fn as_flags(base: &RunConfig, params: &[PrivateParam]) -> Vec<String> {
    let mut probe = base.clone();
    params
        .iter()
        .filter_map(|p| {
            p.literals
                .iter()
                .find(|l| probe.apply_override(&p.key, l).is_ok())
                .map(|l| format!("{}={l}", p.key))
        })
        .collect()
}

/// `key=value` of each parameter's key as `cfg` has it (TOML text), for the start-up line:
/// what the configuration holds after every source, so the line shows a `--set` that won
/// over a parameter too.
pub fn effective(cfg: &RunConfig, params: &[PrivateParam]) -> Vec<String> {
    let Ok(table) = toml::Table::try_from(cfg) else {
        return Vec::new();
    };
    params
        .iter()
        .map(|p| {
            let mut value = None;
            let mut current = Some(&table);
            let parts: Vec<&str> = p.key.split('.').collect();
            for (i, part) in parts.iter().enumerate() {
                let Some(t) = current else { break };
                match t.get(*part) {
                    Some(toml::Value::Table(inner)) if i + 1 < parts.len() => current = Some(inner),
                    Some(v) if i + 1 == parts.len() => value = Some(v.to_string()),
                    _ => current = None,
                }
            }
            format!("{}={}", p.key, value.as_deref().unwrap_or("?"))
        })
        .collect()
}

/// The configuration of `serocs run` with private parameters: the file at `path` (or the
/// defaults), then `params` (checked on their own first, so a problem names the parameter),
/// then the `--set` flags, then validation of the whole.
pub fn configure(
    path: Option<&std::path::Path>,
    params: &[PrivateParam],
    set: &[String],
) -> Result<RunConfig, ParamError> {
    let file = match path {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|source| ConfigError::Io {
                path: p.to_path_buf(),
                source,
            })?;
            RunConfig::parse(&text, &p.display().to_string())?
        }
        None => RunConfig::default(),
    };
    let mut with_params = file.clone();
    apply(&mut with_params, params)?;
    let mut flags = as_flags(&file, params);
    flags.extend(set.iter().cloned());
    Ok(RunConfig::from_sources(path, &flags)?)
}

/// Reads every private parameter of `node` (its resolved name) from the master: one
/// `getParamNames`, then one `getParam` per parameter below the node's name, each bounded by
/// the master client's timeout. A parameter that disappears between the two calls is skipped.
pub fn fetch(master: &MasterClient, node: &str) -> Result<Vec<PrivateParam>, ParamError> {
    let failed = |source| ParamError::Master {
        node: node.to_string(),
        master: master.uri.clone(),
        source: Box::new(source),
    };
    let mut names: Vec<(String, String)> = master
        .get_param_names()
        .map_err(failed)?
        .into_iter()
        .filter_map(|n| config_key(node, &n).map(|k| (n, k)))
        .collect();
    if names.len() > MAX_PRIVATE_PARAMS {
        return Err(ParamError::TooMany(node.to_string()));
    }
    names.sort();
    let mut out = Vec::with_capacity(names.len());
    for (name, key) in names {
        let Some(value) = master.get_param(&name).map_err(failed)? else {
            continue;
        };
        out.push(PrivateParam {
            literals: toml_literals(&name, &value)?,
            name,
            key,
            origin: ParamOrigin::Server,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn param(name: &str, value: Value) -> PrivateParam {
        PrivateParam {
            name: name.into(),
            key: config_key("/lab/serocs", name).unwrap(),
            literals: toml_literals(name, &value).unwrap(),
            origin: ParamOrigin::Server,
        }
    }

    #[test]
    fn private_names_become_configuration_keys() {
        assert_eq!(
            config_key("/serocs", "/serocs/ssa/d_min").as_deref(),
            Some("ssa.d_min")
        );
        assert_eq!(
            config_key("/lab/serocs", "/lab/serocs/ssa/radii/wrist").as_deref(),
            Some("ssa.radii.wrist")
        );
        // Not below the node: another node's parameters, a sibling with a longer name.
        assert_eq!(config_key("/serocs", "/robot_description"), None);
        assert_eq!(config_key("/serocs", "/serocs2/ssa/d_min"), None);
        assert_eq!(config_key("/serocs", "/serocs"), None);
    }

    #[test]
    fn values_keep_their_types() {
        assert_eq!(toml_literals("p", &Value::Int(3)).unwrap(), ["3", "3.0"]);
        assert_eq!(toml_literals("p", &Value::Double(0.2)).unwrap(), ["0.2"]);
        assert_eq!(toml_literals("p", &Value::Double(1.0)).unwrap(), ["1.0"]);
        assert_eq!(toml_literals("p", &Value::Bool(true)).unwrap(), ["true"]);
        // A string stays a string, whatever it looks like.
        let quoted = toml_literals("p", &Value::str("0.2 \"b\"")).unwrap();
        let back: toml::Table = toml::from_str(&format!("v = {}", quoted[0])).unwrap();
        assert_eq!(back["v"], toml::Value::String("0.2 \"b\"".into()));
        assert_eq!(
            toml_literals(
                "p",
                &Value::Array(vec![Value::Int(1), Value::Double(0.5), Value::Int(-2)])
            )
            .unwrap(),
            ["[1, 0.5, -2]", "[1.0, 0.5, -2.0]"]
        );
        let e = toml_literals("/serocs/ssa", &Value::Struct(vec![])).unwrap_err();
        assert_eq!(
            e.to_string(),
            "ROS parameter /serocs/ssa: a struct is not a configuration value"
        );
    }

    #[test]
    fn parameters_set_their_keys_and_an_int_fits_a_float_key() {
        let mut c = RunConfig::default();
        apply(
            &mut c,
            &[
                param("/lab/serocs/ssa/d_min", Value::Double(0.21)),
                param("/lab/serocs/ros/diagnostics_hz", Value::Int(5)),
                param(
                    "/lab/serocs/ros/tf_links",
                    Value::str("robot_state_publisher"),
                ),
                param("/lab/serocs/record/enabled", Value::Bool(false)),
            ],
        )
        .unwrap();
        assert_eq!(c.ssa.d_min, 0.21);
        assert_eq!(c.ros.diagnostics_hz, 5.0);
        assert_eq!(c.ros.tf_links, crate::config::TfLinks::RobotStatePublisher);
    }

    #[test]
    fn errors_name_the_parameter_and_leave_the_configuration_alone() {
        let mut c = RunConfig::default();
        let before = c.clone();
        let unknown = apply(
            &mut c,
            &[param("/lab/serocs/ssa/d_mni", Value::Double(0.2))],
        )
        .unwrap_err()
        .to_string();
        assert!(
            unknown
                .starts_with("ROS parameter /lab/serocs/ssa/d_mni (configuration key ssa.d_mni): ")
                && unknown.contains("unknown key `d_mni`"),
            "{unknown}"
        );
        let wrong_type = apply(&mut c, &[param("/lab/serocs/ssa/d_min", Value::Bool(true))])
            .unwrap_err()
            .to_string();
        assert!(
            wrong_type
                .starts_with("ROS parameter /lab/serocs/ssa/d_min (configuration key ssa.d_min): "),
            "{wrong_type}"
        );
        let out_of_range = apply(
            &mut c,
            &[
                param("/lab/serocs/ros/diagnostics_hz", Value::Double(5.0)),
                param("/lab/serocs/ssa/d_min", Value::Double(-0.1)),
            ],
        )
        .unwrap_err()
        .to_string();
        assert!(
            out_of_range.starts_with(
                "with the ROS private parameters /lab/serocs/ros/diagnostics_hz, /lab/serocs/ssa/d_min: "
            ) && out_of_range.contains("ssa.d_min: must be > 0"),
            "{out_of_range}"
        );
        assert_eq!(c, before, "a failed apply changes nothing");
    }

    #[test]
    fn arguments_are_read_like_set_values() {
        let args = vec![
            ("ssa/d_min".to_string(), "0.25".to_string()),
            (
                "ros/tf_links".to_string(),
                "robot_state_publisher".to_string(),
            ),
        ];
        let params = from_arguments("/serocs", &args);
        assert_eq!(params[0].key, "ssa.d_min");
        assert_eq!(params[0].name, "_ssa/d_min:=");
        let mut c = RunConfig::default();
        apply(&mut c, &params).unwrap();
        assert_eq!(c.ssa.d_min, 0.25);
        assert_eq!(
            as_flags(&RunConfig::default(), &params),
            ["ssa.d_min=0.25", "ros.tf_links=robot_state_publisher"]
        );
    }

    #[test]
    fn set_flags_win_over_parameters_which_win_over_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("serocs.toml");
        std::fs::write(&file, "[ssa]\nd_min = 0.3\n[ros]\ndiagnostics_hz = 3.0\n").unwrap();
        let params = [
            param("/lab/serocs/ssa/d_min", Value::Double(0.22)),
            param("/lab/serocs/ros/diagnostics_hz", Value::Int(4)),
        ];
        let c = configure(Some(&file), &params, &[]).unwrap();
        assert_eq!((c.ssa.d_min, c.ros.diagnostics_hz), (0.22, 4.0));
        let c = configure(Some(&file), &params, &["ssa.d_min=0.25".to_string()]).unwrap();
        assert_eq!((c.ssa.d_min, c.ros.diagnostics_hz), (0.25, 4.0));
        assert_eq!(
            effective(&c, &params),
            ["ssa.d_min=0.25", "ros.diagnostics_hz=4.0"]
        );
        let c = configure(Some(&file), &[], &[]).unwrap();
        assert_eq!((c.ssa.d_min, c.ros.diagnostics_hz), (0.3, 3.0));
    }
}
