//! The CSV trajectory format.
//!
//! ```text
//! t,x,y,z,action,trial,subject
//! 0.00,0.950,-0.220,0.120,0,1,s01
//! 0.05,0.949,-0.219,0.121,0,1,s01
//! ```
//! * First line: exactly the header `t,x,y,z,action,trial,subject`.
//! * `t` seconds, `x y z` metres (finite decimals, each coordinate within ±[`MAX_COORDINATE_M`]);
//!   `action`: an action label in 0–[`MAX_ACTION`] (the four motions of the data sets);
//!   `trial`: an unsigned integer; `subject`: non-empty `[A-Za-z0-9_.-]`. Comma-separated, no
//!   quoting, no spaces.
//! * At most [`MAX_FILE_BYTES`] (the file is read whole).
//! * Consecutive rows with the same `(subject, trial)` form one trajectory; a pair may not
//!   reappear later, and `t` must increase strictly inside a trajectory.
//! * Lines starting with `#` are comments; blank lines are not allowed except at the end.
//!
//! Any violation is a [`DataError::Parse`] naming file, line and column.

use super::{DataError, Sample, Trajectory};
use nalgebra::Vector3;
use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::Path;

/// The required header line.
pub const HEADER: &str = "t,x,y,z,action,trial,subject";

/// The largest action label: the data sets' four motions are 0–3
/// ([`super::synthetic::MOTIONS`]); a 99 is a corrupt file, not a fifth motion the predictor
/// was trained on.
pub const MAX_ACTION: u32 = super::synthetic::MOTIONS - 1;

/// The largest coordinate magnitude, m: ten metres from the origin of any tracker or robot
/// frame is beyond any cell a wrist is recorded in; ±1e9 m is a unit or export error.
pub const MAX_COORDINATE_M: f64 = 10.0;

/// The largest CSV file read, bytes (256 MiB: about four million rows, some fifty hours of a
/// wrist at 20 Hz); the file is held in memory while it is parsed.
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// The column names, for the messages.
const COLUMNS: [&str; 7] = ["t", "x", "y", "z", "action", "trial", "subject"];

/// Parses CSV text; `path` names the source in errors and provenance.
pub fn parse(text: &str, path: &str) -> Result<Vec<Trajectory>, DataError> {
    let err = |line: usize, column: usize, message: String| DataError::Parse {
        path: path.into(),
        line,
        column,
        message,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l))
        .filter(|(_, l)| !l.starts_with('#'));
    match lines.next() {
        Some((_, h)) if h.trim_end_matches('\r') == HEADER => {}
        Some((n, h)) => {
            return Err(err(
                n,
                1,
                format!("expected header {HEADER:?}, found {h:?}"),
            ));
        }
        None => return Err(err(1, 1, "empty file: missing header".into())),
    }
    let mut out: Vec<Trajectory> = Vec::new();
    let mut seen: HashSet<(String, u32)> = HashSet::new();
    let mut blank_at: Option<usize> = None;
    for (n, raw) in lines {
        let line = raw.trim_end_matches('\r');
        if line.is_empty() {
            blank_at.get_or_insert(n);
            continue;
        }
        if let Some(b) = blank_at {
            return Err(err(b, 1, "blank line inside the data".into()));
        }
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != 7 {
            let column = if fields.len() < 7 {
                fields.len() + 1
            } else {
                8
            };
            return Err(err(
                n,
                column,
                format!("expected 7 fields, found {}", fields.len()),
            ));
        }
        let mut num = [0.0; 4];
        for (c, v) in num.iter_mut().enumerate() {
            *v = fields[c]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    err(
                        n,
                        c + 1,
                        format!("{}: {:?} is not a finite number", COLUMNS[c], fields[c]),
                    )
                })?;
            if c > 0 && v.abs() > MAX_COORDINATE_M {
                return Err(err(
                    n,
                    c + 1,
                    format!(
                        "{}: {} m is outside [-{MAX_COORDINATE_M}, {MAX_COORDINATE_M}] m",
                        COLUMNS[c], fields[c]
                    ),
                ));
            }
        }
        let uint = |c: usize| {
            fields[c].parse::<u32>().map_err(|_| {
                err(
                    n,
                    c + 1,
                    format!("{}: {:?} is not an unsigned integer", COLUMNS[c], fields[c]),
                )
            })
        };
        let (action, trial) = (uint(4)?, uint(5)?);
        if action > MAX_ACTION {
            return Err(err(
                n,
                5,
                format!("action: {action} is not an action label 0–{MAX_ACTION}"),
            ));
        }
        let subject = fields[6];
        if subject.is_empty()
            || !subject
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || "_.-".contains(ch))
        {
            return Err(err(
                n,
                7,
                format!("subject {subject:?} must be non-empty [A-Za-z0-9_.-]"),
            ));
        }
        let sample = Sample {
            t: num[0],
            wrist: Vector3::new(num[1], num[2], num[3]),
            action,
        };
        match out.last_mut() {
            Some(tr) if tr.subject == subject && tr.trial == trial => {
                let prev = tr.samples.last().map(|s| s.t).unwrap_or(f64::NEG_INFINITY);
                if sample.t <= prev {
                    return Err(err(
                        n,
                        1,
                        format!("time {} does not increase (previous {prev})", sample.t),
                    ));
                }
                tr.samples.push(sample);
            }
            _ => {
                if !seen.insert((subject.to_owned(), trial)) {
                    return Err(err(
                        n,
                        6,
                        format!("trial {trial} of subject {subject} reappears after other rows"),
                    ));
                }
                out.push(Trajectory {
                    samples: vec![sample],
                    subject: subject.to_owned(),
                    trial,
                    motion: action,
                    source: path.to_owned(),
                });
            }
        }
    }
    Ok(out)
}

/// Reads and parses a CSV file.
pub fn load(path: &Path) -> Result<Vec<Trajectory>, DataError> {
    let p = path.display().to_string();
    let io = |source| DataError::Io {
        path: p.clone(),
        source,
    };
    let len = std::fs::metadata(path).map_err(io)?.len();
    if len > MAX_FILE_BYTES {
        return Err(DataError::Parse {
            path: p.clone(),
            line: 1,
            column: 1,
            message: format!("{len} bytes is more than the {MAX_FILE_BYTES} a CSV file may hold"),
        });
    }
    let text = std::fs::read_to_string(path).map_err(io)?;
    parse(&text, &p)
}

/// Formats trajectories as CSV (full `f64` round-trip precision).
pub fn to_string(data: &[Trajectory]) -> String {
    let mut s = String::new();
    s.push_str(HEADER);
    s.push('\n');
    for tr in data {
        for x in &tr.samples {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{}",
                x.t, x.wrist.x, x.wrist.y, x.wrist.z, x.action, tr.trial, tr.subject
            );
        }
    }
    s
}

/// Writes trajectories to a CSV file.
pub fn save(path: &Path, data: &[Trajectory]) -> Result<(), DataError> {
    std::fs::write(path, to_string(data)).map_err(|source| DataError::Io {
        path: path.display().to_string(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bad(text: &str) -> (usize, usize, String) {
        match parse(text, "f.csv") {
            Err(DataError::Parse {
                path,
                line,
                column,
                message,
            }) => {
                assert_eq!(path, "f.csv");
                (line, column, message)
            }
            other => panic!("expected parse error, got {other:?}"),
        }
    }

    fn lc(text: &str) -> (usize, usize) {
        let (l, c, _) = bad(text);
        (l, c)
    }

    #[test]
    fn parses_and_round_trips() {
        let text = "# comment\nt,x,y,z,action,trial,subject\n0,1,2,3,0,1,s1\n0.05,1.5,2,3,0,1,s1\n0,0,0,0,2,2,s1\n\n";
        let d = parse(text, "f.csv").unwrap();
        assert_eq!(d.len(), 2);
        assert_eq!(d[0].samples.len(), 2);
        assert_eq!(d[0].samples[1].wrist, Vector3::new(1.5, 2.0, 3.0));
        assert_eq!(
            (d[1].trial, d[1].motion, d[1].subject.as_str()),
            (2, 2, "s1")
        );
        let again = parse(&to_string(&d), "f.csv").unwrap();
        assert_eq!(again, d);
    }

    #[test]
    fn every_bad_row_names_line_and_column() {
        assert_eq!(bad("t,x,y\n").0, 1);
        assert_eq!(bad("").0, 1);
        let h = "t,x,y,z,action,trial,subject\n";
        assert_eq!(lc(&format!("{h}0,1,2,3,0,1\n")), (2, 7));
        assert_eq!(lc(&format!("{h}0,1,nan,3,0,1,s\n")), (2, 3));
        assert_eq!(lc(&format!("{h}0,1,inf,3,0,1,s\n")), (2, 3));
        assert_eq!(lc(&format!("{h}0,1,2,x,0,1,s\n")), (2, 4));
        assert_eq!(lc(&format!("{h}0,1,2,3,-1,1,s\n")), (2, 5));
        assert_eq!(lc(&format!("{h}0,1,2,3,0,1.5,s\n")), (2, 6));
        assert_eq!(lc(&format!("{h}0,1,2,3,0,1,a b\n")), (2, 7));
        assert_eq!(lc(&format!("{h}0,1,2,3,0,1,s\n0,1,2,3,0,1,s\n")), (3, 1));
        assert_eq!(
            lc(&format!("{h}0,1,2,3,0,1,s\n0,1,2,3,0,2,s\n1,1,2,3,0,1,s\n")),
            (4, 6)
        );
        assert_eq!(lc(&format!("{h}0,1,2,3,0,1,s\n\n1,1,2,3,0,1,s\n")), (3, 1));
        assert_eq!(lc(&format!("{h}0,1,2,3,0,1,s,extra\n")), (2, 8));
    }

    /// Issue #17, defect 5: an action label or a coordinate out of range is refused, naming
    /// the file, the line and the field.
    #[test]
    fn out_of_range_labels_and_coordinates_name_line_and_field() {
        let h = "t,x,y,z,action,trial,subject\n";
        let (l, c, m) = bad(&format!("{h}0,1,2,3,0,1,s\n0.05,1,2,3,99,1,s\n"));
        assert_eq!((l, c), (3, 5));
        assert_eq!(m, "action: 99 is not an action label 0–3");
        let (l, c, m) = bad(&format!("{h}0,1,-1e9,3,0,1,s\n"));
        assert_eq!((l, c), (2, 3));
        assert_eq!(m, "y: -1e9 m is outside [-10, 10] m");
        assert_eq!(lc(&format!("{h}0,1,2,10.001,0,1,s\n")), (2, 4));
        // The edges are in range.
        parse(&format!("{h}0,-10,10,0,3,1,s\n"), "f.csv").unwrap();
        let e = DataError::Parse {
            path: "f.csv".into(),
            line: 3,
            column: 5,
            message: "action: 99 is not an action label 0–3".into(),
        };
        assert_eq!(
            e.to_string(),
            "f.csv:3:5: action: 99 is not an action label 0–3"
        );
    }
}
