//! Maps byte offsets in a TOML file to line/column and key paths, and key paths back to lines,
//! so every configuration error can say `file:line: section.key: …`.
//!
//! The scanner understands `[table]` headers (dotted ones too, `[ssa.radii]`) and
//! `key = value` lines (dotted keys too); a key inside an inline table
//! (`radii = { wrist = 0.1 }`) is found at the line of the table's key. For anything else it
//! returns `None` and the error simply has no line.

use super::ConfigError;

/// 1-based line and column (in characters) of byte `offset`.
pub(super) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..floor_char_boundary(text, offset)];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

fn floor_char_boundary(text: &str, mut i: usize) -> usize {
    while i > 0 && !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// A `[table]` or `[[table]]` header's name, if the line is one.
fn header(line: &str) -> Option<String> {
    let t = strip_comment(line).trim();
    let inner = t
        .strip_prefix("[[")
        .and_then(|r| r.strip_suffix("]]"))
        .or_else(|| t.strip_prefix('[').and_then(|r| r.strip_suffix(']')))?;
    Some(unquote(inner.trim()))
}

/// The key of a `key = value` line.
fn key_of(line: &str) -> Option<String> {
    let t = line.trim_start();
    if t.starts_with('#') || t.starts_with('[') {
        return None;
    }
    let (k, _) = t.split_once('=')?;
    let k = k.trim();
    (!k.is_empty()).then(|| unquote(k))
}

fn strip_comment(line: &str) -> &str {
    line.split_once('#').map_or(line, |(a, _)| a)
}

fn unquote(s: &str) -> String {
    s.split('.')
        .map(|p| p.trim().trim_matches('"').trim_matches('\''))
        .collect::<Vec<_>>()
        .join(".")
}

fn join(table: &str, key: &str) -> String {
    if table.is_empty() {
        key.to_string()
    } else {
        format!("{table}.{key}")
    }
}

/// The key path of the entry that holds byte `offset` (a header's own name when the offset is
/// on a header line).
pub(super) fn key_at(text: &str, offset: usize) -> Option<String> {
    let (target, _) = line_col(text, offset);
    let mut table = String::new();
    let mut last_key: Option<String> = None;
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        if let Some(h) = header(line) {
            if n == target {
                return Some(h);
            }
            table = h;
            last_key = None;
            continue;
        }
        if let Some(k) = key_of(line) {
            last_key = Some(k);
        }
        if n == target {
            // A continuation line of a multi-line value belongs to the last key above it.
            return last_key.map(|k| join(&table, &k));
        }
    }
    None
}

/// The 1-based line where `key_path` (`section.key`, deeper paths, optionally with an
/// `[index]` suffix) is set in `text`: the key itself, else the nearest enclosing key that is
/// set (an inline table, `radii = { … }`, holds `ssa.radii.wrist`).
pub(super) fn line_of(text: &str, key_path: &str) -> Option<usize> {
    let mut wanted = key_path.split('[').next().unwrap_or(key_path);
    loop {
        if let Some(line) = exact_line_of(text, wanted) {
            return Some(line);
        }
        wanted = &wanted[..wanted.rfind('.')?];
    }
}

fn exact_line_of(text: &str, wanted: &str) -> Option<usize> {
    let mut table = String::new();
    for (i, line) in text.lines().enumerate() {
        if let Some(h) = header(line) {
            table = h;
            continue;
        }
        if let Some(k) = key_of(line)
            && join(&table, &k) == wanted
        {
            return Some(i + 1);
        }
    }
    None
}

/// Whether `--set set_key` set the key of issue `issue_key` (itself, or a table holding it:
/// `--set ssa.radii={…}` sets `ssa.radii.wrist`, `--set human.anchor=[…]` sets
/// `human.anchor[1]`).
fn set_by(set_key: &str, issue_key: &str) -> bool {
    let base = issue_key.split('[').next().unwrap_or(issue_key);
    base == set_key
        || base
            .strip_prefix(set_key)
            .is_some_and(|r| r.starts_with('.'))
}

/// Says where each validation issue's key was set: `--set` when a flag in `set` set it
/// (flags apply after the file), else `file:line` when `file` (text, origin) sets it.
pub(super) fn place_issues(
    err: ConfigError,
    file: Option<(&str, &str)>,
    set: &[String],
) -> ConfigError {
    match err {
        ConfigError::Invalid(mut issues) => {
            for issue in &mut issues {
                if set.iter().any(|k| set_by(k, &issue.key)) {
                    issue.location = Some("--set".into());
                } else if let Some((text, origin)) = file
                    && let Some(line) = line_of(text, &issue.key)
                {
                    issue.location = Some(format!("{origin}:{line}"));
                }
            }
            ConfigError::Invalid(issues)
        }
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "# top\nname = 1\n[ssa]\nd_min = 0.1 # m\n\"eta\" = [\n  1,\n]\n[ cfs ]\n";

    #[test]
    fn offsets_map_to_lines_and_keys() {
        let at = |needle: &str| TEXT.find(needle).unwrap();
        assert_eq!(line_col(TEXT, at("0.1")), (4, 9));
        assert_eq!(key_at(TEXT, at("0.1")).as_deref(), Some("ssa.d_min"));
        assert_eq!(key_at(TEXT, at("1,")).as_deref(), Some("ssa.eta"));
        assert_eq!(key_at(TEXT, at("name")).as_deref(), Some("name"));
        assert_eq!(key_at(TEXT, at("cfs")).as_deref(), Some("cfs"));
        assert_eq!(key_at(TEXT, at("# top")), None);
    }

    #[test]
    fn keys_map_back_to_lines() {
        assert_eq!(line_of(TEXT, "ssa.d_min"), Some(4));
        assert_eq!(line_of(TEXT, "ssa.eta[1]"), Some(5));
        assert_eq!(line_of(TEXT, "cfs.horizon"), None);
    }

    #[test]
    fn nested_keys_map_to_their_own_line_or_their_table_s() {
        let text = "[ssa]\nradii = { wrist = -1.0, forearm = 0.05 }\n[cfs]\nradii.wrist = 0.1\n\
                    [cfs.radii]\nforearm = 0.2\n";
        assert_eq!(line_of(text, "ssa.radii.wrist"), Some(2));
        assert_eq!(line_of(text, "cfs.radii.wrist"), Some(4));
        assert_eq!(line_of(text, "cfs.radii.forearm"), Some(6));
        assert_eq!(line_of(text, "ssa.d_min"), None);
    }

    #[test]
    fn a_key_set_on_the_command_line_is_placed_there() {
        assert!(set_by("ssa.d_min", "ssa.d_min"));
        assert!(set_by("ssa.radii", "ssa.radii.wrist"));
        assert!(set_by("human.anchor", "human.anchor[1]"));
        assert!(!set_by("ssa.d", "ssa.d_min"));
        assert!(!set_by("ssa.radii.wrist", "ssa.radii"));
    }
}
