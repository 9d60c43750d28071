//! Loader of the human_assembly recordings (Intelligent Control Lab, CMU; RealSense D415 +
//! OpenPose): `TaskT/HumanH/trialN.txt`, one frame per line, 18 space-separated floats in metres
//! (left wrist, **right wrist (columns 4–6)**, left elbow, right elbow, left shoulder, right
//! shoulder), in the camera frame.
//!
//! The frame rate is **not documented** upstream: it is a parameter ([`DEFAULT_FRAME_RATE_HZ`]
//! unless told otherwise) and every report that uses the set must state it. Since the predictors
//! and the error metric work per step, the rate only sets the time stamps (and so the gap test).
//!
//! Missing detections: OpenPose writes `nan` when it lost a joint. A frame whose right wrist is
//! `nan` is a **missed frame**: it is dropped (counted in [`HumanAssemblySet::missing_frames`]) and
//! the time stamps of the other frames keep their frame index, so the gap is visible downstream
//! and the predictors restart their window there instead of mixing non-consecutive samples. Any
//! other malformed value (text, `inf`, a wrong number of fields) is an error naming file, line
//! and column.
//!
//! Mapping: subject = `HumanH`, trial id = `100·T + N`, action label = motion = `T − 1`
//! (the assembly task is the only motion class the set provides).

use super::{DataError, Sample, Trajectory};
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

/// Assumed frame rate: the paper's 20 Hz tracking rate (the set does not say; its median
/// right-wrist step of ~4.5 mm per frame is consistent with 15–30 Hz hand speeds of 7–14 cm/s).
pub const DEFAULT_FRAME_RATE_HZ: f64 = 20.0;

/// Parses one recording. `path` names the source in errors.
/// A loaded set.
#[derive(Debug, Clone, PartialEq)]
pub struct HumanAssemblySet {
    /// One trajectory per recording (missed frames removed).
    pub trajectories: Vec<Trajectory>,
    /// Frames read.
    pub frames: usize,
    /// Frames dropped because the right wrist was `nan` (missed detection).
    pub missing_frames: usize,
}

/// Parses one recording; returns the trajectory and the number of missed (`nan`) frames.
/// `path` names the source in errors.
pub fn parse_trial(
    text: &str,
    path: &str,
    frame_rate_hz: f64,
    subject: &str,
    trial: u32,
    action: u32,
) -> Result<(Trajectory, usize), DataError> {
    let mut samples = Vec::new();
    let mut frame = 0usize;
    let mut missing = 0usize;
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.len() != 18 {
            return Err(DataError::Parse {
                path: path.into(),
                line: n,
                column: if fields.len() < 18 {
                    fields.len() + 1
                } else {
                    19
                },
                message: format!("expected 18 values, found {}", fields.len()),
            });
        }
        let mut v = [0.0; 3];
        let mut lost = false;
        for (c, out) in v.iter_mut().enumerate() {
            let col = 3 + c; // 0-based column of the right wrist x, y, z
            let x = fields[col]
                .parse::<f64>()
                .ok()
                .filter(|x| !x.is_infinite())
                .ok_or_else(|| DataError::Parse {
                    path: path.into(),
                    line: n,
                    column: col + 1,
                    message: format!(
                        "{:?} is neither a finite number nor nan (missed detection)",
                        fields[col]
                    ),
                })?;
            lost |= x.is_nan();
            *out = x;
        }
        if lost {
            missing += 1;
        } else {
            samples.push(Sample {
                t: frame as f64 / frame_rate_hz,
                wrist: Vector3::from(v),
                action,
            });
        }
        frame += 1;
    }
    let traj = Trajectory {
        samples,
        subject: subject.into(),
        trial,
        motion: action,
        source: format!("{path} (human_assembly, frame rate {frame_rate_hz} Hz assumed)"),
    };
    Ok((traj, missing))
}

/// Loads every `Task*/Human*/trial*.txt` under `dir`, sorted by task, subject, trial.
pub fn load(dir: &Path, frame_rate_hz: f64) -> Result<HumanAssemblySet, DataError> {
    if !(frame_rate_hz.is_finite() && frame_rate_hz > 0.0) {
        return Err(DataError::Invalid(format!(
            "frame rate {frame_rate_hz} Hz must be > 0"
        )));
    }
    let io = |p: &Path, source| DataError::Io {
        path: p.display().to_string(),
        source,
    };
    let mut files: Vec<(u32, String, u32, PathBuf)> = Vec::new();
    for task in std::fs::read_dir(dir).map_err(|e| io(dir, e))? {
        let task = task.map_err(|e| io(dir, e))?.path();
        let Some(t) = number_after(&task, "Task") else {
            continue;
        };
        if !task.is_dir() {
            continue;
        }
        for human in std::fs::read_dir(&task).map_err(|e| io(&task, e))? {
            let human = human.map_err(|e| io(&task, e))?.path();
            if number_after(&human, "Human").is_none() || !human.is_dir() {
                continue;
            }
            let subject = human
                .file_name()
                .and_then(|s| s.to_str())
                .unwrap_or_default()
                .to_owned();
            for f in std::fs::read_dir(&human).map_err(|e| io(&human, e))? {
                let f = f.map_err(|e| io(&human, e))?.path();
                let stem = f.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
                if f.extension().and_then(|e| e.to_str()) != Some("txt") {
                    continue;
                }
                if let Some(n) = stem
                    .strip_prefix("trial")
                    .and_then(|s| s.parse::<u32>().ok())
                {
                    files.push((t, subject.clone(), n, f));
                }
            }
        }
    }
    if files.is_empty() {
        return Err(DataError::Invalid(format!(
            "{}: no TaskT/HumanH/trialN.txt files",
            dir.display()
        )));
    }
    files.sort();
    let mut set = HumanAssemblySet {
        trajectories: Vec::new(),
        frames: 0,
        missing_frames: 0,
    };
    for (t, subject, n, f) in files {
        let text = std::fs::read_to_string(&f).map_err(|e| io(&f, e))?;
        let (tr, missing) = parse_trial(
            &text,
            &f.display().to_string(),
            frame_rate_hz,
            &subject,
            100 * t + n,
            t.saturating_sub(1),
        )?;
        set.frames += tr.samples.len() + missing;
        set.missing_frames += missing;
        set.trajectories.push(tr);
    }
    Ok(set)
}

/// Where the repository ships the set (MIT, with its LICENSE and README beside it), relative
/// to the repository root.
pub const SHIPPED_DIR: &str = "data/human_assembly";

/// Where a checkout finds the set without being told: [`SHIPPED_DIR`] under `repo_root`, when
/// it is a directory.
pub fn find_near(repo_root: &Path) -> Option<PathBuf> {
    Some(repo_root.join(SHIPPED_DIR)).filter(|p| p.is_dir())
}

fn number_after(p: &Path, prefix: &str) -> Option<u32> {
    p.file_name()?.to_str()?.strip_prefix(prefix)?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn right_wrist_columns_and_errors() {
        let row: Vec<String> = (0..18).map(|i| format!("{}", i as f64 * 0.1)).collect();
        let text = format!("{}\n{}\n", row.join(" "), row.join(" "));
        let (tr, missing) = parse_trial(&text, "x.txt", 10.0, "Human1", 101, 0).unwrap();
        assert_eq!((tr.samples.len(), missing), (2, 0));
        assert!((tr.samples[0].wrist - Vector3::new(0.3, 0.4, 0.5)).norm() < 1e-12);
        assert_eq!(tr.samples[1].t, 0.1);
        let mut lost = row.clone();
        lost[4] = "nan".into();
        let (tr, missing) = parse_trial(
            &format!("{}\n{}\n{}\n", row.join(" "), lost.join(" "), row.join(" ")),
            "x.txt",
            10.0,
            "H",
            1,
            0,
        )
        .unwrap();
        assert_eq!(missing, 1);
        assert_eq!(tr.samples.len(), 2);
        assert_eq!(
            tr.samples[1].t, 0.2,
            "time keeps the frame index across the missed frame"
        );
        for bad_value in ["inf", "abc"] {
            let mut bad = row.clone();
            bad[4] = bad_value.into();
            match parse_trial(
                &format!("{}\n{}\n", row.join(" "), bad.join(" ")),
                "x.txt",
                10.0,
                "H",
                1,
                0,
            ) {
                Err(DataError::Parse {
                    line: 2, column: 5, ..
                }) => {}
                other => panic!("{other:?}"),
            }
        }
        match parse_trial("1 2 3\n", "x.txt", 10.0, "H", 1, 0) {
            Err(DataError::Parse {
                line: 1, column: 4, ..
            }) => {}
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn loads_the_real_set_when_present() {
        let Some(dir) = find_near(&Path::new(env!("CARGO_MANIFEST_DIR")).join("..")) else {
            eprintln!("SKIP: human_assembly data not found next to the repository");
            return;
        };
        let set = load(&dir, DEFAULT_FRAME_RATE_HZ).unwrap();
        let d = &set.trajectories;
        assert_eq!(d.len(), 20);
        assert!((20_000..21_000).contains(&set.frames), "{}", set.frames);
        assert!(
            set.missing_frames < set.frames / 10,
            "{} missed",
            set.missing_frames
        );
        // Median right-wrist step ≈ 4.5 mm per frame (README).
        let mut steps: Vec<f64> = d
            .iter()
            .flat_map(|t| {
                t.samples
                    .windows(2)
                    .map(|w| (w[1].wrist - w[0].wrist).norm())
            })
            .collect();
        steps.sort_by(f64::total_cmp);
        let med = steps[steps.len() / 2];
        assert!((0.003..0.006).contains(&med), "median step {med}");
    }
}
