//! Stock rviz 1.14 draws the robot and the human from `serocs run` with the shipped
//! `docs/rviz/serocs.rviz` (issue #14): rviz under Xvfb, its screen read from the framebuffer
//! file Xvfb keeps (`-fbdir`, XWD format, decoded by `serocs_tests::xwd`), and checked for
//! - a 3D view of a real size (the columns and rows mostly of rviz's background colour span at
//!   least 40 % of the screen each way: a dock that squeezes the view to nothing fails);
//! - FANUC yellow covering at least [`MIN_ROBOT_FRACTION`] of that view: the RobotModel display
//!   drew the URDF's visual geometry from `robot_description` and the link frames on `/tf`;
//! - the human's violet ([`palette::HUMAN`]) covering at least [`MIN_HUMAN_PIXELS`]: the human
//!   markers arrived and were drawn;
//! - rviz subscribed to every serocs display topic (as `rostopic info` reports).
//!
//! Without visuals in the URDF (before issue #14) there is no yellow; with the old layout's
//! Time panel in the left dock there is no 3D view. The last screen is kept in the test's
//! temporary folder and its path printed when the check fails.

mod ros1_support;

use ros1_support::*;
use serocs_bridge::ros1::telemetry::palette;
use serocs_tests::{drain, serocs_binary, workspace_root, xwd};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Part of the 3D view the arm must cover. With the shipped camera the arm covers about 2.3 %
/// of the view (1200×900 screen); 1 % leaves room for the poses of the fetching task, and an
/// arm without visuals gives no yellow at all.
const MIN_ROBOT_FRACTION: f64 = 0.01;
/// Pixels of the human's colour that must show: its wrist sphere alone is about 5000.
const MIN_HUMAN_PIXELS: usize = 500;
/// The Xvfb screen, the size the issue found the layout broken at.
const SCREEN: (usize, usize) = (1200, 900);
/// rviz's background (`Background Color: 48; 48; 48` in the shipped config).
const BACKGROUND: [u8; 3] = [48, 48, 48];

/// Kills the child on drop (a failed assertion must not leave a process running).
struct Reaper(Child);

impl Drop for Reaper {
    fn drop(&mut self) {
        terminate(&mut self.0);
    }
}

/// FANUC yellow under rviz's lighting: red bright, green 0.55–0.95 of red, little blue.
/// Shading scales the channels together, so the ratios hold across the lit and dark sides.
fn is_robot_yellow([r, g, b]: [u8; 3]) -> bool {
    let (r, g, b) = (f64::from(r), f64::from(g), f64::from(b));
    r >= 90.0 && g >= 0.55 * r && g <= 0.95 * r && b <= 0.35 * r
}

/// The human's violet: red and blue both well above green (no TF axis, grid, robot or
/// prediction colour is).
fn is_human([r, g, b]: [u8; 3]) -> bool {
    let want = palette::HUMAN;
    debug_assert!(want.r > 2.0 * want.g && want.b > 2.0 * want.g);
    let (r, g, b) = (u32::from(r), u32::from(g), u32::from(b));
    r >= 70 && b >= 70 && 2 * g <= r.min(b)
}

/// What one screen shows.
#[derive(Debug, Default)]
struct Seen {
    /// Bounding box of the background colour: the 3D view, (x0, y0, x1, y1) exclusive.
    view: Option<(usize, usize, usize, usize)>,
    robot_pixels: usize,
    human_pixels: usize,
}

impl Seen {
    fn view_size(&self) -> (usize, usize) {
        self.view
            .map_or((0, 0), |(x0, y0, x1, y1)| (x1 - x0, y1 - y0))
    }

    fn robot_fraction(&self) -> f64 {
        let (w, h) = self.view_size();
        if w * h == 0 {
            return 0.0;
        }
        self.robot_pixels as f64 / (w * h) as f64
    }

    fn view_is_large(&self) -> bool {
        let (w, h) = self.view_size();
        w * 10 >= SCREEN.0 * 4 && h * 10 >= SCREEN.1 * 4
    }

    fn passes(&self) -> bool {
        self.view_is_large()
            && self.robot_fraction() >= MIN_ROBOT_FRACTION
            && self.human_pixels >= MIN_HUMAN_PIXELS
    }
}

/// Finds the 3D view as the columns and rows that are at least a fifth background colour (a
/// few background-grey pixels in the panels' icons do not count), then counts the robot's and
/// the human's pixels inside it.
fn look(img: &xwd::Image) -> Seen {
    let mut seen = Seen::default();
    let (mut per_col, mut per_row) = (vec![0usize; img.width], vec![0usize; img.height]);
    for (y, row) in img.pixels.chunks_exact(img.width).enumerate() {
        for (x, p) in row.iter().enumerate() {
            if *p == BACKGROUND {
                per_col[x] += 1;
                per_row[y] += 1;
            }
        }
    }
    let span = |counts: &[usize], across: usize| {
        let mut hits = (0..counts.len()).filter(|&i| counts[i] * 5 >= across);
        let first = hits.next()?;
        Some((first, hits.next_back().unwrap_or(first) + 1))
    };
    let (Some((x0, x1)), Some((y0, y1))) = (span(&per_col, img.height), span(&per_row, img.width))
    else {
        return seen;
    };
    seen.view = Some((x0, y0, x1, y1));
    for y in y0..y1 {
        for x in x0..x1 {
            let p = img.at(x, y);
            seen.robot_pixels += usize::from(is_robot_yellow(p));
            seen.human_pixels += usize::from(is_human(p));
        }
    }
    seen
}

#[test]
fn stock_rviz_draws_the_robot_and_the_human_from_serocs_run() {
    let Some(rviz) = serocs_tests::require_peer("/usr/bin/rviz") else {
        return;
    };
    let Some(xvfb) = serocs_tests::require_peer("/usr/bin/Xvfb") else {
        return;
    };
    let Some(master) = Master::start() else {
        return;
    };
    let serocs = serocs_binary();
    let mut run = Command::new(&serocs);
    run.current_dir(workspace_root())
        .args(["run", "--duration", "120", "--quiet"])
        .args(["--set", "lcm.enabled=false"])
        .args(["--set", &format!("ros.master_uri={}", master.uri())])
        .env("ROS_MASTER_URI", master.uri())
        .env("ROS_IP", "127.0.0.1")
        .env("ROS_HOME", master.home.path())
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut session = Reaper(run.spawn().expect("serocs starts"));
    let (_out, err) = (
        drain(session.0.stdout.take()),
        drain(session.0.stderr.take()),
    );

    let fb = tempfile::tempdir().unwrap();
    let display = (0..50)
        .map(|k| 90 + (std::process::id() as usize + k) % 400)
        .find(|d| !std::path::Path::new(&format!("/tmp/.X{d}-lock")).exists())
        .expect("a free X display");
    let display = format!(":{display}");
    let screen = format!("{}x{}x24", SCREEN.0, SCREEN.1);
    let mut x = Command::new(xvfb);
    x.args([
        display.as_str(),
        "-screen",
        "0",
        screen.as_str(),
        "-nolisten",
        "tcp",
    ])
    .arg("-fbdir")
    .arg(fb.path())
    .stdout(Stdio::null())
    .stderr(Stdio::null());
    let _xserver = Reaper(x.spawn().unwrap());
    let shot = fb.path().join("Xvfb_screen0");
    let deadline = Instant::now() + Duration::from_secs(10);
    while !shot.exists() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(shot.exists(), "Xvfb wrote no framebuffer file {shot:?}");

    let config = workspace_root().join("docs/rviz/serocs.rviz");
    let mut r = master.command(rviz.to_str().unwrap());
    r.args(["-d", config.to_str().unwrap()])
        .env("DISPLAY", &display)
        .env("LIBGL_ALWAYS_SOFTWARE", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    let mut viewer = Reaper(r.spawn().unwrap());

    // Bounded wait until rviz has drawn the arm and the human; the last look is the verdict.
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut seen = Seen::default();
    let mut last = Vec::new();
    while Instant::now() < deadline {
        std::thread::sleep(Duration::from_secs(1));
        if let Ok(bytes) = std::fs::read(&shot) {
            seen = look(&xwd::decode(&bytes).expect("Xvfb's screen decodes"));
            last = bytes;
        }
        if seen.passes() || viewer.0.try_wait().unwrap().is_some() {
            break;
        }
    }
    let alive = viewer.0.try_wait().unwrap().is_none();
    let topics = [
        "/serocs/human_markers",
        "/serocs/prediction_markers",
        "/serocs/plan_markers",
        "/tf",
        "/tf_static",
    ];
    let missing: Vec<&str> = topics
        .into_iter()
        .filter(|t| {
            !master
                .run("/usr/bin/rostopic", &["info", t], Duration::from_secs(10))
                .contains("/rviz")
        })
        .collect();
    let serocs_alive = session.0.try_wait().unwrap().is_none();
    drop(viewer);
    drop(session);
    let err = err.join().unwrap_or_default();
    let err_tail: String = {
        let lines: Vec<&str> = err.lines().collect();
        lines[lines.len().saturating_sub(10)..].join("\n")
    };
    let kept = std::env::temp_dir().join(format!("serocs_rviz_{}.xwd", std::process::id()));
    if !seen.passes() {
        let _ = std::fs::write(&kept, &last);
    }
    let why = || format!("{seen:?}, last screen in {kept:?}; serocs stderr:\n{err_tail}");
    assert!(alive, "rviz exited; {}", why());
    assert!(serocs_alive, "serocs run exited early; {}", why());
    assert!(
        seen.view_is_large(),
        "the 3D view is {:?} px, less than 40 % of the {SCREEN:?} screen each way; {}",
        seen.view_size(),
        why()
    );
    assert!(
        seen.robot_fraction() >= MIN_ROBOT_FRACTION,
        "FANUC yellow covers {:.2} % of the 3D view, want ≥ {} %: rviz drew no arm; {}",
        100.0 * seen.robot_fraction(),
        100.0 * MIN_ROBOT_FRACTION,
        why()
    );
    assert!(
        seen.human_pixels >= MIN_HUMAN_PIXELS,
        "{} pixels of the human's colour, want ≥ {MIN_HUMAN_PIXELS}; {}",
        seen.human_pixels,
        why()
    );
    assert!(missing.is_empty(), "rviz did not subscribe to {missing:?}");
}
