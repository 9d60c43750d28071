//! Inverse kinematics of the flange: damped least squares on the model's own Jacobian.
//!
//! A task's Cartesian goals become joint targets once, when the task is loaded
//! ([`crate::task::Task::resolve`]), so this runs outside the control tick: it is written for
//! clarity and a clear failure, not for speed (it does not allocate either).
//!
//! The method is the damped least-squares (Levenberg–Marquardt) step
//! `Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`, where `e` is the flange's position error (and, for a full pose
//! goal, its rotation error as a rotation vector) and `J` the matching rows of the flange's
//! geometric Jacobian. The damping keeps the step bounded near singularities and adapts
//! (smaller after a step that lowers the error, larger after one that does not), so the solver
//! is a short gradient step far from a solution and Gauss–Newton near one. Each step is scaled
//! down to at most [`IkOptions::max_step`] per joint and the result clamped into the joint
//! limits, so every iterate — and every answer — lies within the limits. When the seed leads
//! to a local minimum, fixed restart points are tried ([`IkOptions::restarts`]).

use nalgebra::{Isometry3, Matrix3, Matrix6, Point3, UnitQuaternion, Vector3, Vector6};

use super::{DOF, JointVector, RobotModel};

/// What the flange must reach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IkGoal {
    /// Position and orientation of the flange frame, root frame.
    Pose(Isometry3<f64>),
    /// Position of the flange origin only, m, root frame; the orientation is left free.
    Position(Vector3<f64>),
}

impl IkGoal {
    /// The goal's flange position, m, root frame.
    pub fn position(&self) -> Vector3<f64> {
        match self {
            Self::Pose(p) => p.translation.vector,
            Self::Position(p) => *p,
        }
    }

    /// The goal's flange orientation, `None` when it is free.
    pub fn orientation(&self) -> Option<UnitQuaternion<f64>> {
        match self {
            Self::Pose(p) => Some(p.rotation),
            Self::Position(_) => None,
        }
    }
}

/// Tolerances and step control of [`flange_ik`].
///
/// The tolerances decide success (1 µm and 1 µrad by default: far below the arm's
/// repeatability, far above rounding). They do not decide where the solver stops: within them
/// it keeps refining as long as each step still halves the error, so a regular solution is
/// returned to machine precision and a task's joint targets do not depend on the seed the
/// solver started from (see [`flange_ik`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Largest accepted distance between the flange and the goal position, m, > 0.
    pub position_tolerance: f64,
    /// Largest accepted rotation angle between the flange and the goal orientation, rad, > 0
    /// (ignored for [`IkGoal::Position`]).
    pub orientation_tolerance: f64,
    /// Iterations of each start before it is given up, ≥ 1 (one iteration is one forward
    /// kinematics evaluation).
    pub max_iterations: usize,
    /// Initial damping λ² added to `J Jᵀ`, > 0. It adapts during the solve (Levenberg–Marquardt,
    /// within [10⁻⁸, 10⁶] times this value), so it mostly sets the size of the first steps.
    /// The error mixes metres and radians; the arm's reach of about 1 m makes them comparable.
    pub damping: f64,
    /// Largest change of any joint in one iteration, rad, > 0.
    pub max_step: f64,
    /// Further starts tried when the seed does not lead to a solution (see [`flange_ik`]); 0
    /// makes the solve purely local. The default, 64, solves each of the tests' 200 random
    /// reachable LR Mate poses from a random seed (with 32, one of them stays unsolved).
    pub restarts: usize,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self {
            position_tolerance: 1e-6,
            orientation_tolerance: 1e-6,
            max_iterations: 500,
            damping: 1e-4,
            max_step: 0.2,
            restarts: 64,
        }
    }
}

impl IkOptions {
    /// Checks every field; the error names the field.
    pub fn validate(&self) -> Result<(), IkError> {
        let positive = [
            ("position_tolerance", self.position_tolerance),
            ("orientation_tolerance", self.orientation_tolerance),
            ("damping", self.damping),
            ("max_step", self.max_step),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(IkError::BadOption {
                    field,
                    why: format!("must be finite and > 0, got {value}"),
                });
            }
        }
        if self.max_iterations == 0 {
            return Err(IkError::BadOption {
                field: "max_iterations",
                why: "must be >= 1, got 0".into(),
            });
        }
        Ok(())
    }
}

/// A joint solution and how close it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Joint positions, rad, within the model's limits.
    pub q: JointVector,
    /// Distance from the flange to the goal position, m.
    pub position_error_m: f64,
    /// Rotation angle from the flange to the goal orientation, rad (0 for a position goal).
    pub orientation_error_rad: f64,
    /// Iterations used.
    pub iterations: usize,
}

/// Why [`flange_ik`] found no solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// No joint vector within the limits brought the flange within the tolerances: the goal
    /// is out of reach, blocked by the joint limits, or the solver got stuck from this seed.
    #[error(
        "goal out of reach: the best solution found leaves the flange {position_error_m:.4} m from the goal position ({:.4}, {:.4}, {:.4}) m{} after {iterations} iterations from {starts} starts (tolerances {position_tolerance:.1e} m, {orientation_tolerance:.1e} rad)",
        goal_position.x, goal_position.y, goal_position.z,
        describe_orientation(*goal_orientation, *orientation_error_rad)
    )]
    Unreachable {
        /// Distance of the best solution's flange from the goal position, m.
        position_error_m: f64,
        /// Rotation angle of the best solution's flange from the goal orientation, rad (0 when
        /// the orientation is free).
        orientation_error_rad: f64,
        /// The goal position, m, root frame.
        goal_position: Vector3<f64>,
        /// The goal orientation, `None` when free.
        goal_orientation: Option<UnitQuaternion<f64>>,
        /// The best joint vector found (within the limits; boxed to keep the error small).
        best_q: Box<JointVector>,
        /// Iterations run, over all starts.
        iterations: usize,
        /// Starts tried: the seed and the restarts.
        starts: usize,
        /// The position tolerance that was not met, m.
        position_tolerance: f64,
        /// The orientation tolerance, rad.
        orientation_tolerance: f64,
    },
    /// The goal or the seed has a NaN or infinite entry.
    #[error("IK {what} is not finite: {value}")]
    NotFinite {
        /// "goal position", "goal orientation" or "seed".
        what: &'static str,
        /// The offending value, as printed.
        value: String,
    },
    /// An [`IkOptions`] field is out of range.
    #[error("IK option {field}: {why}")]
    BadOption {
        /// The field.
        field: &'static str,
        /// What is wrong with it.
        why: String,
    },
}

/// The orientation part of an [`IkError::Unreachable`] message.
fn describe_orientation(goal: Option<UnitQuaternion<f64>>, error: f64) -> String {
    match goal {
        None => " (orientation free)".to_string(),
        Some(r) => {
            let (roll, pitch, yaw) = r.euler_angles();
            format!(
                " and {error:.4} rad from the goal orientation (roll, pitch, yaw) = ({roll:.4}, {pitch:.4}, {yaw:.4}) rad"
            )
        }
    }
}

/// Damped least-squares IK of the model's flange ([`RobotModel::flange`]) to `goal`, starting
/// from `seed` (clamped into the joint limits first).
///
/// Local first: the solution the seed leads to is returned when there is one, so the seed picks
/// the arm's configuration (elbow up or down, wrist flipped or not) and consecutive goals
/// seeded from each other's solutions stay on one branch. Only when the seed leads nowhere (a
/// local minimum, or joint limits in the way) are further starts tried: [`IkOptions::restarts`]
/// points of a Halton sequence over the joint box, the same points every call, so the answer is
/// deterministic. The error reports how close the best iterate of all starts came.
pub fn flange_ik(
    model: &RobotModel,
    goal: &IkGoal,
    seed: &JointVector,
    options: &IkOptions,
) -> Result<IkSolution, IkError> {
    options.validate()?;
    let goal_position = goal.position();
    if !goal_position.iter().all(|v| v.is_finite()) {
        return Err(IkError::NotFinite {
            what: "goal position",
            value: format!("{:?}", goal_position.as_slice()),
        });
    }
    if let Some(r) = goal.orientation()
        && !r.coords.iter().all(|v| v.is_finite())
    {
        return Err(IkError::NotFinite {
            what: "goal orientation",
            value: format!("{:?}", r.coords.as_slice()),
        });
    }
    if !seed.iter().all(|v| v.is_finite()) {
        return Err(IkError::NotFinite {
            what: "seed",
            value: format!("{:?}", seed.as_slice()),
        });
    }
    let mut best = match descend(model, goal, seed, options) {
        Ok(solution) => return Ok(solution),
        Err(best) => best,
    };
    let mut iterations = best.iterations;
    for k in 1..=options.restarts {
        match descend(model, goal, &restart_seed(model, k), options) {
            Ok(mut solution) => {
                solution.iterations += iterations;
                return Ok(solution);
            }
            Err(b) => {
                iterations += b.iterations;
                if b.score < best.score {
                    best = b;
                }
            }
        }
    }
    Err(IkError::Unreachable {
        position_error_m: best.position_error,
        orientation_error_rad: best.orientation_error,
        goal_position,
        goal_orientation: goal.orientation(),
        best_q: Box::new(best.q),
        iterations,
        starts: options.restarts + 1,
        position_tolerance: options.position_tolerance,
        orientation_tolerance: options.orientation_tolerance,
    })
}

/// The best iterate of a descent that did not converge.
struct Best {
    /// Position error over its tolerance plus orientation error over its tolerance.
    score: f64,
    q: JointVector,
    position_error: f64,
    orientation_error: f64,
    /// Iterations the descent ran.
    iterations: usize,
}

/// Restart point `k` (1-based): the `k`-th point of the Halton sequence (bases 2, 3, 5, 7, 11,
/// 13, one per joint) scaled into the joint box. Spread evenly without a random generator, so a
/// task resolves the same way on every machine. A joint without limits (continuous) spans ±π.
fn restart_seed(model: &RobotModel, k: usize) -> JointVector {
    const BASES: [usize; 6] = [2, 3, 5, 7, 11, 13];
    let limits = model.limits();
    JointVector::from_fn(|j, _| {
        let (mut f, mut x, mut i) = (1.0, 0.0, k);
        while i > 0 {
            f /= BASES[j] as f64;
            x += f * (i % BASES[j]) as f64;
            i /= BASES[j];
        }
        let lo = limits.lower[j].max(-std::f64::consts::PI);
        let hi = limits.upper[j].min(std::f64::consts::PI);
        lo + x * (hi - lo)
    })
}

/// The flange's error at one joint vector.
struct Eval {
    q: JointVector,
    poses: crate::robot::LinkPoses,
    /// Goal position minus flange position, m.
    ep: Vector3<f64>,
    /// Rotation vector from the flange to the goal orientation, rad (`None`: free).
    er: Option<Vector3<f64>>,
    position_error: f64,
    orientation_error: f64,
    /// Position error over its tolerance plus orientation error over its tolerance: ≤ 1 is
    /// success.
    score: f64,
    /// `|e|²`, the least-squares objective the steps decrease.
    objective: f64,
}

fn evaluate(model: &RobotModel, goal: &IkGoal, q: JointVector, options: &IkOptions) -> Eval {
    let (link, offset) = model.flange();
    let poses = model.fk(&q);
    let pose = model.frame_pose(&poses, link, &offset);
    let ep = goal.position() - pose.translation.vector;
    let er = goal
        .orientation()
        .map(|r| (r * pose.rotation.inverse()).scaled_axis());
    let position_error = ep.norm();
    let orientation_error = er.map_or(0.0, |e| e.norm());
    Eval {
        q,
        poses,
        ep,
        er,
        position_error,
        orientation_error,
        score: position_error / options.position_tolerance
            + orientation_error / options.orientation_tolerance,
        objective: position_error * position_error + orientation_error * orientation_error,
    }
}

impl Eval {
    fn solution(&self, iterations: usize) -> IkSolution {
        IkSolution {
            q: self.q,
            position_error_m: self.position_error,
            orientation_error_rad: self.orientation_error,
            iterations,
        }
    }
}

/// The damped least-squares step `Jᵀ (J Jᵀ + λ² I)⁻¹ e` at `at`, limited to `max_step` per
/// joint. A joint resting on a limit that the step would push further out is taken out of the
/// step (its Jacobian column zeroed and the step solved again): plain clamping would leave the
/// other joints making the move that assumed it, and the descent would stall on the limit.
fn damped_step(model: &RobotModel, at: &Eval, lambda2: f64, max_step: f64) -> Option<JointVector> {
    let (link, offset) = model.flange();
    let limits = model.limits();
    let q = &at.q;
    let flange = model
        .frame_pose(&at.poses, link, &offset)
        .translation
        .vector;
    let mut jac = model.frame_jacobian(&at.poses, link, &Point3::from(flange));
    let mut step = None;
    // At most one more solve per joint that gets locked on its limit.
    for _ in 0..=DOF {
        let ep = at.ep;
        step = match at.er {
            Some(er) => {
                let e = Vector6::new(ep.x, ep.y, ep.z, er.x, er.y, er.z);
                let jjt = jac * jac.transpose() + Matrix6::identity() * lambda2;
                jjt.cholesky().map(|c| jac.transpose() * c.solve(&e))
            }
            None => {
                let jp = jac.fixed_rows::<3>(0);
                let jjt = jp * jp.transpose() + Matrix3::identity() * lambda2;
                jjt.cholesky().map(|c| jp.transpose() * c.solve(&ep))
            }
        };
        let s = step?;
        let blocked = (0..DOF).find(|&j| {
            jac.column(j).amax() > 0.0
                && ((q[j] <= limits.lower[j] && s[j] < 0.0)
                    || (q[j] >= limits.upper[j] && s[j] > 0.0))
        });
        match blocked {
            Some(j) => jac.column_mut(j).fill(0.0),
            None => break,
        }
    }
    let step = step?;
    let max = step.amax();
    Some(if max > max_step {
        step * (max_step / max)
    } else {
        step
    })
}

/// One Levenberg–Marquardt descent from `seed`: damped least-squares steps whose damping
/// adapts — a step that lowers `|e|²` is taken and the damping divided by 4 (towards the
/// Gauss–Newton step, which converges fast near a solution, singular ones included), a step
/// that does not is refused and the damping multiplied by 4 (towards a short gradient step).
/// Damping at its ceiling without progress is a local minimum: the descent gives up early, so
/// the iterations go to the restarts.
fn descend(
    model: &RobotModel,
    goal: &IkGoal,
    seed: &JointVector,
    options: &IkOptions,
) -> Result<IkSolution, Best> {
    let limits = model.limits();
    let lambda2_min = options.damping * 1e-8;
    let lambda2_max = options.damping * 1e6;
    let mut lambda2 = options.damping;
    let mut current = evaluate(model, goal, limits.clamp(seed), options);
    // Score of the iterate before `current`, for the refinement rule below.
    let mut previous_score = f64::INFINITY;
    let mut iteration = 0;
    while iteration < options.max_iterations {
        // Within the tolerances, keep refining while each step still halves the error: near a
        // regular solution the error falls by orders of magnitude per step down to rounding,
        // so the answer is the solution itself to machine precision, whatever the seed.
        if current.score <= 1.0 && (current.score == 0.0 || current.score > 0.5 * previous_score) {
            return Ok(current.solution(iteration));
        }
        iteration += 1;
        let Some(step) = damped_step(model, &current, lambda2, options.max_step) else {
            // J Jᵀ + λ²I is positive definite for λ² > 0: a failed factorisation means NaN
            // crept in (a degenerate model); the iterate so far is the answer to report.
            break;
        };
        let candidate = evaluate(model, goal, limits.clamp(&(current.q + step)), options);
        if candidate.objective < current.objective {
            previous_score = current.score;
            current = candidate;
            lambda2 = (lambda2 * 0.25).max(lambda2_min);
        } else if current.score <= 1.0 {
            // No step lowers the error any more: rounding is reached.
            return Ok(current.solution(iteration));
        } else if lambda2 >= lambda2_max {
            break;
        } else {
            lambda2 = (lambda2 * 4.0).min(lambda2_max);
        }
    }
    if current.score <= 1.0 {
        return Ok(current.solution(iteration));
    }
    Err(Best {
        score: current.score,
        q: current.q,
        position_error: current.position_error,
        orientation_error: current.orientation_error,
        iterations: iteration,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn model() -> RobotModel {
        RobotModel::from_urdf_str(include_str!("../../urdf/lrmate200id7l.urdf")).unwrap()
    }

    fn flange_pose(m: &RobotModel, q: &JointVector) -> Isometry3<f64> {
        let (link, off) = m.flange();
        m.frame_pose(&m.fk(q), link, &off)
    }

    /// A joint vector drawn uniformly inside the limits (J4 and J6 within ±π: the other turns
    /// reach the same poses).
    fn random_q(m: &RobotModel, rng: &mut ChaCha8Rng) -> JointVector {
        let l = m.limits();
        JointVector::from_fn(|j, _| {
            let (lo, hi) = (
                l.lower[j].max(-std::f64::consts::PI),
                l.upper[j].min(std::f64::consts::PI),
            );
            rng.random_range(lo..hi)
        })
    }

    #[test]
    fn fk_of_ik_matches_random_reachable_poses() {
        let m = model();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let opts = IkOptions::default();
        let trials = 200;
        let mut failures = Vec::new();
        for trial in 0..trials {
            let q_true = random_q(&m, &mut rng);
            let seed = random_q(&m, &mut rng);
            let target = flange_pose(&m, &q_true);
            match flange_ik(&m, &IkGoal::Pose(target), &seed, &opts) {
                Ok(sol) => {
                    let got = flange_pose(&m, &sol.q);
                    let dp = (got.translation.vector - target.translation.vector).norm();
                    let dr = (got.rotation * target.rotation.inverse()).angle();
                    assert!(dp < 1e-3 && dr < 1e-3, "trial {trial}: {dp} m, {dr} rad");
                    // What the solver reports is what FK gives, and within its tolerances.
                    assert!((sol.position_error_m - dp).abs() < 1e-9, "trial {trial}");
                    assert!(
                        sol.position_error_m <= opts.position_tolerance,
                        "trial {trial}"
                    );
                    assert!(sol.orientation_error_rad <= opts.orientation_tolerance);
                    assert!(m.limits().contains(&sol.q), "trial {trial}: {:?}", sol.q);
                }
                Err(e) => failures.push((trial, q_true.as_slice().to_vec(), e.to_string())),
            }
        }
        assert!(
            failures.is_empty(),
            "{} of {trials} failed: {failures:#?}",
            failures.len()
        );
    }

    #[test]
    fn position_goals_leave_the_orientation_free() {
        let m = model();
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let opts = IkOptions::default();
        for trial in 0..200 {
            let target = flange_pose(&m, &random_q(&m, &mut rng)).translation.vector;
            let seed = random_q(&m, &mut rng);
            let sol = flange_ik(&m, &IkGoal::Position(target), &seed, &opts)
                .unwrap_or_else(|e| panic!("trial {trial}: {e}"));
            let got = flange_pose(&m, &sol.q).translation.vector;
            assert!(
                (got - target).norm() < 1e-3,
                "trial {trial}: {got:?} vs {target:?}"
            );
            assert_eq!(sol.orientation_error_rad, 0.0);
            assert!(m.limits().contains(&sol.q), "trial {trial}: {:?}", sol.q);
        }
    }

    #[test]
    fn a_goal_out_of_reach_is_a_clear_error() {
        let m = model();
        // 3 m in front of the base: the LR Mate 200iD/7L reaches about 0.9 m.
        let goal = IkGoal::Pose(Isometry3::translation(3.0, 0.0, 0.5));
        let err = flange_ik(&m, &goal, &JointVector::zeros(), &IkOptions::default()).unwrap_err();
        let IkError::Unreachable {
            position_error_m,
            goal_position,
            best_q,
            starts,
            ..
        } = &err
        else {
            panic!("{err:?}");
        };
        assert!(*position_error_m > 1.5 && *position_error_m < 3.0, "{err}");
        assert_eq!(*goal_position, Vector3::new(3.0, 0.0, 0.5));
        assert!(m.limits().contains(best_q));
        assert_eq!(*starts, 65);
        // The best attempt really is that far from the goal.
        let got = flange_pose(&m, best_q).translation.vector;
        assert!(((got - goal_position).norm() - position_error_m).abs() < 1e-9);
        let text = err.to_string();
        assert!(text.contains("out of reach"), "{text}");
        assert!(text.contains("(3.0000, 0.0000, 0.5000) m"), "{text}");
        assert!(
            text.contains(&format!("{position_error_m:.4} m from the goal")),
            "{text}"
        );
        // Position only: the same, and the message says the orientation was free.
        let err = flange_ik(
            &m,
            &IkGoal::Position(Vector3::new(3.0, 0.0, 0.5)),
            &JointVector::zeros(),
            &IkOptions::default(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("orientation free"), "{err}");
    }

    #[test]
    fn solutions_stay_inside_the_joint_limits() {
        // J1 limited to ±0.5 rad: a pose made with J1 = 1.0 cannot be reached (turning the arm
        // round, J1 = 1.0 − π, is outside the limits too), and nothing outside them is offered.
        let urdf = include_str!("../../urdf/lrmate200id7l.urdf").replacen(
            r#"<limit lower="-2.967060" upper="2.967060""#,
            r#"<limit lower="-0.5" upper="0.5""#,
            1,
        );
        let narrow = RobotModel::from_urdf_str(&urdf).unwrap();
        assert_eq!(narrow.limits().upper[0], 0.5);
        let q = JointVector::from_row_slice(&[1.0, 0.3, -0.3, 0.0, -1.2, 0.0]);
        let target = flange_pose(&model(), &q);
        let err = flange_ik(&narrow, &IkGoal::Pose(target), &q, &IkOptions::default());
        let Err(IkError::Unreachable {
            best_q,
            position_error_m,
            ..
        }) = err
        else {
            panic!("{err:?}");
        };
        assert!(narrow.limits().contains(&best_q), "{best_q:?}");
        assert!(best_q[0] <= 0.5 && position_error_m > 1e-3);
        // The same pose with J1 inside the limits is found, from a seed outside them.
        let q = JointVector::from_row_slice(&[0.4, 0.3, -0.3, 0.0, -1.2, 0.0]);
        let target = flange_pose(&model(), &q);
        let sol = flange_ik(
            &narrow,
            &IkGoal::Pose(target),
            &(q * 3.0),
            &IkOptions::default(),
        )
        .unwrap();
        assert!(narrow.limits().contains(&sol.q));
        assert!(
            (flange_pose(&narrow, &sol.q).translation.vector - target.translation.vector).norm()
                < 1e-6
        );
    }

    #[test]
    fn bad_options_and_inputs_name_the_field() {
        let m = model();
        let goal = IkGoal::Position(Vector3::new(0.4, 0.0, 0.4));
        let q = JointVector::zeros();
        let cases: [(IkOptions, &str); 5] = [
            (
                IkOptions {
                    position_tolerance: 0.0,
                    ..IkOptions::default()
                },
                "position_tolerance",
            ),
            (
                IkOptions {
                    orientation_tolerance: f64::NAN,
                    ..IkOptions::default()
                },
                "orientation_tolerance",
            ),
            (
                IkOptions {
                    damping: -1.0,
                    ..IkOptions::default()
                },
                "damping",
            ),
            (
                IkOptions {
                    max_step: f64::INFINITY,
                    ..IkOptions::default()
                },
                "max_step",
            ),
            (
                IkOptions {
                    max_iterations: 0,
                    ..IkOptions::default()
                },
                "max_iterations",
            ),
        ];
        for (opts, field) in cases {
            let err = flange_ik(&m, &goal, &q, &opts).unwrap_err();
            assert!(
                matches!(err, IkError::BadOption { field: f, .. } if f == field),
                "{err}"
            );
            assert!(err.to_string().contains(field), "{err}");
        }
        let err = flange_ik(
            &m,
            &IkGoal::Position(Vector3::new(f64::NAN, 0.0, 0.0)),
            &q,
            &IkOptions::default(),
        );
        assert!(
            matches!(
                err,
                Err(IkError::NotFinite {
                    what: "goal position",
                    ..
                })
            ),
            "{err:?}"
        );
        let mut bad_seed = q;
        bad_seed[3] = f64::INFINITY;
        let err = flange_ik(&m, &goal, &bad_seed, &IkOptions::default());
        assert!(
            matches!(err, Err(IkError::NotFinite { what: "seed", .. })),
            "{err:?}"
        );
    }

    #[test]
    fn a_seed_on_the_solution_returns_it() {
        // A regular pose: the answer is the seed's own solution, refined to rounding, so the
        // seed picks the branch and two nearby seeds agree to machine precision.
        let m = model();
        let q = JointVector::from_row_slice(&[0.3, 0.2, -0.4, 0.5, 0.6, 0.7]);
        let target = IkGoal::Pose(flange_pose(&m, &q));
        let a = flange_ik(&m, &target, &q, &IkOptions::default()).unwrap();
        let b = flange_ik(&m, &target, &q.add_scalar(0.05), &IkOptions::default()).unwrap();
        assert!((a.q - q).amax() < 1e-12, "{:?}", a.q - q);
        assert!((b.q - q).amax() < 1e-12, "{:?}", b.q - q);
        assert!(b.position_error_m < 1e-12 && b.orientation_error_rad < 1e-12);
    }
}
