//! CPU time per thread of this process, from `/proc/self/task/<tid>/stat` (Linux), so
//! `serocs run` can report what each thread (control, FANUC, LCM, ROS, recorder) costs.

use std::fs;

/// CPU time used by one thread.
#[derive(Debug, Clone, PartialEq)]
pub struct ThreadCpu {
    /// Kernel thread id.
    pub tid: u32,
    /// Thread name (`comm`, at most 15 bytes as the kernel keeps it).
    pub name: String,
    /// User plus system CPU time, seconds.
    pub cpu_seconds: f64,
}

/// Clock ticks per second of `/proc` times. Linux reports `utime`/`stime` in USER_HZ, which is
/// 100 on every mainstream architecture (it is fixed ABI, independent of the kernel's HZ).
const USER_HZ: f64 = 100.0;

/// CPU time of every thread of this process; empty where `/proc` is not available.
pub fn threads() -> Vec<ThreadCpu> {
    let Ok(dir) = fs::read_dir("/proc/self/task") else {
        return Vec::new();
    };
    let mut out: Vec<ThreadCpu> = dir
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let tid: u32 = e.file_name().to_str()?.parse().ok()?;
            let stat = fs::read_to_string(e.path().join("stat")).ok()?;
            parse_stat(tid, &stat)
        })
        .collect();
    out.sort_by_key(|t| t.tid);
    out
}

/// Parses one `stat` line: `tid (comm) state ppid … utime stime …` (fields 14 and 15). The
/// name may contain spaces and parentheses, so it is taken up to the last `)`.
fn parse_stat(tid: u32, stat: &str) -> Option<ThreadCpu> {
    let open = stat.find('(')?;
    let close = stat.rfind(')')?;
    let name = stat.get(open + 1..close)?.to_string();
    let rest: Vec<&str> = stat.get(close + 1..)?.split_whitespace().collect();
    // rest[0] is field 3 (state); utime is field 14 → rest[11], stime field 15 → rest[12].
    let utime: f64 = rest.get(11)?.parse().ok()?;
    let stime: f64 = rest.get(12)?.parse().ok()?;
    Some(ThreadCpu {
        tid,
        name,
        cpu_seconds: (utime + stime) / USER_HZ,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_names_with_spaces_and_parens() {
        let line = "4242 (serocs (ctl) x) S 1 2 3 4 5 6 7 8 9 10 250 50 0 0 20 0 1 0";
        let t = parse_stat(4242, line).unwrap();
        assert_eq!(t.name, "serocs (ctl) x");
        assert!((t.cpu_seconds - 3.0).abs() < 1e-12);
    }

    #[test]
    fn reads_this_process() {
        let ts = threads();
        if std::path::Path::new("/proc/self/task").exists() {
            assert!(!ts.is_empty());
        }
    }

    #[test]
    fn garbage_is_none() {
        assert!(parse_stat(1, "").is_none());
        assert!(parse_stat(1, "1 (x").is_none());
        assert!(parse_stat(1, "1 (x) S 1").is_none());
    }
}
