//! Maps byte offsets in a TOML file to line/column and key paths, and key paths back to lines,
//! so every configuration error can say `file:line: section.key: …`.
//!
//! The run configuration is two levels deep (`[section]` then `key = value`), which is all this
//! scanner understands; for anything else it returns `None` and the error simply has no key.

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

/// The 1-based line where `key_path` (`section.key`, optionally with an `[index]` suffix) is
/// set in `text`.
pub(super) fn line_of(text: &str, key_path: &str) -> Option<usize> {
    let wanted = key_path.split('[').next().unwrap_or(key_path);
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

/// Adds the file and line to each validation issue whose key is set in `text`.
pub(super) fn place_issues(err: ConfigError, text: &str, origin: &str) -> ConfigError {
    match err {
        ConfigError::Invalid(mut issues) => {
            for issue in &mut issues {
                if let Some(line) = line_of(text, &issue.key) {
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
}
