//! The per-cycle safety controller.

use nalgebra::{SMatrix, Vector3};

use super::active_set::{ActiveSetOutcome, ActiveSetQp};
use super::qp::{ProjectionQp, Row};
use super::{HumanState, MAX_HUMAN_STATES, MAX_SAFETY_ROWS, SsaParamError, SsaParams};
use crate::geometry::capsule_capsule;
use crate::params::ParamErrors;
use crate::robot::{DOF, JointVector, LinkPoses, MAX_CAPSULES, RobotModel};

/// Candidate pairs per cycle: every human state × part × robot capsule.
const MAX_CANDIDATES: usize = MAX_HUMAN_STATES * 2 * MAX_CAPSULES;

/// A robot–human closest pair, surface points in the root frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPair {
    /// Closest point on the robot capsule's surface, m.
    pub robot_point: Vector3<f64>,
    /// Closest point on the human part's surface (margin included), m.
    pub human_point: Vector3<f64>,
    /// Signed surface distance, m.
    pub distance: f64,
    /// Chain link carrying the robot capsule (0 = root).
    pub link: usize,
    /// Index into the `humans` slice.
    pub human_index: usize,
    /// 0 = wrist sphere, 1 = forearm capsule.
    pub part: usize,
}

/// What one cycle of the safety controller decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SsaOutput {
    /// The joint velocity command to send, rad/s (always within the velocity limits and the
    /// position limits reachable in one cycle).
    pub u: JointVector,
    /// Largest safety index over all pairs, m² (−∞ without humans).
    pub phi_max: f64,
    /// Smallest robot–human surface distance for the current observation (states with
    /// `time_ahead == 0`, or all states if none), m (+∞ without humans).
    pub min_distance: f64,
    /// Number of safety rows in the projection.
    pub active: usize,
    /// The command differs from `u_ref`.
    pub intervened: bool,
    /// No command satisfied every row: the retreat (or stop) fallback was sent.
    pub fallback: bool,
    /// clarabel interior-point iterations spent this cycle (0 unless the active-set method
    /// declined the projection and clarabel solved it).
    pub qp_iterations: u32,
    /// Active-set changes the Goldfarb–Idnani solver made this cycle (0 when the command came
    /// from `u_ref`, the clamp or the one-row closed form).
    pub active_set_steps: u32,
    /// The closest pair behind `min_distance`.
    pub closest: Option<ClosestPair>,
    /// Per chain link, its closest pair to the current human.
    pub link_closest: [Option<ClosestPair>; DOF + 1],
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    phi: f64,
    row: Row,
    rhs: f64,
    /// In the projection: always when φ ≥ 0; a φ < 0 row only when the command would otherwise
    /// leave the safe set.
    used: bool,
}

/// The SSA safety controller. Build once with [`SafetyController::new`]; call
/// [`SafetyController::project`] every cycle. The steady-state cycle does not allocate on our
/// side: all buffers are fixed-size or pre-sized here.
#[derive(Debug)]
pub struct SafetyController {
    model: RobotModel,
    params: SsaParams,
    q_inv: SMatrix<f64, DOF, DOF>,
    diagonal_q: bool,
    poses: LinkPoses,
    u_prev: JointVector,
    candidates: [Candidate; MAX_CANDIDATES],
    active_set: ActiveSetQp,
    qp: ProjectionQp,
    qp_iterations: u32,
    active_set_steps: u32,
}

impl SafetyController {
    /// Validates `params` and sets up the solvers (allocates; call at start-up).
    pub fn new(model: &RobotModel, params: SsaParams) -> Result<Self, SsaParamError> {
        params.validate()?;
        let q_inv = params
            .q_weight
            .try_inverse()
            .ok_or_else(|| SsaParamError(ParamErrors::one("q_weights", "Q is singular")))?;
        let active_set = ActiveSetQp::new(&params.q_weight).ok_or_else(|| {
            SsaParamError(ParamErrors::one("q_weights", "Q has no Cholesky factor"))
        })?;
        Ok(Self {
            model: model.clone(),
            q_inv,
            diagonal_q: (0..DOF)
                .all(|i| (0..DOF).all(|j| i == j || params.q_weight[(i, j)] == 0.0)),
            poses: LinkPoses::default(),
            u_prev: JointVector::zeros(),
            candidates: [Candidate {
                phi: 0.0,
                row: Row::zeros(),
                rhs: 0.0,
                used: false,
            }; MAX_CANDIDATES],
            active_set,
            qp: ProjectionQp::new(params.q_weight, MAX_SAFETY_ROWS),
            qp_iterations: 0,
            active_set_steps: 0,
            params,
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &SsaParams {
        &self.params
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Sets the joint velocity the robot currently has (by default the last command: the
    /// robot is modelled as `q̇ = u`). Use after start-up or when a measured velocity is known.
    pub fn set_velocity(&mut self, qd: &JointVector) {
        self.u_prev = *qd;
    }

    /// The joint velocity used for `ḋ` in φ (the last command unless set).
    pub fn velocity(&self) -> &JointVector {
        &self.u_prev
    }

    /// Command bounds for this cycle: velocity limits and the position limits reachable in
    /// `dt`.
    pub fn command_bounds(&self, q: &JointVector, dt: f64) -> (JointVector, JointVector) {
        let lim = self.model.limits();
        let mut lo = JointVector::zeros();
        let mut hi = JointVector::zeros();
        for j in 0..DOF {
            let v = lim.velocity[j] * self.params.velocity_scale;
            lo[j] = (-v).max((lim.lower[j] - q[j]) / dt).min(v);
            hi[j] = v.min((lim.upper[j] - q[j]) / dt).max(-v);
            if lo[j] > hi[j] {
                lo[j] = hi[j];
            }
        }
        (lo, hi)
    }

    /// One control cycle: projects `u_ref` onto the safe commands for joint positions `q`,
    /// the human states `humans` (current + predicted, at most [`MAX_HUMAN_STATES`]; extra
    /// states are ignored) and the cycle period `dt` (s, > 0).
    pub fn project(
        &mut self,
        q: &JointVector,
        u_ref: &JointVector,
        humans: &[HumanState],
        dt: f64,
    ) -> SsaOutput {
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 1e-3 };
        self.model.forward_kinematics(q, &mut self.poses);
        let (lo, hi) = self.command_bounds(q, dt);
        let p = &self.params;
        let humans = &humans[..humans.len().min(MAX_HUMAN_STATES)];
        let any_current = humans.iter().any(|h| h.time_ahead <= 0.0);

        let mut out = SsaOutput {
            u: *u_ref,
            phi_max: f64::NEG_INFINITY,
            min_distance: f64::INFINITY,
            active: 0,
            intervened: false,
            fallback: false,
            qp_iterations: 0,
            active_set_steps: 0,
            closest: None,
            link_closest: [None; DOF + 1],
        };
        self.qp_iterations = 0;
        self.active_set_steps = 0;
        let mut n_cand = 0;
        let mut worst: Option<(f64, Row)> = None;
        for (hi_idx, h) in humans.iter().enumerate() {
            let body = h.body(&p.radii);
            let current = !any_current || h.time_ahead <= 0.0;
            for (part_idx, part) in body.parts().iter().enumerate() {
                let Some(part) = part else { continue };
                for c in 0..self.poses.n_capsules {
                    let cap = &self.poses.capsules[c];
                    let link = self.poses.capsule_links[c];
                    let sep = capsule_capsule(cap, &part.capsule);
                    let d = sep.distance;
                    if current {
                        let pair = ClosestPair {
                            robot_point: sep.surface_a(cap.radius),
                            human_point: sep.surface_b(part.capsule.radius),
                            distance: d,
                            link,
                            human_index: hi_idx,
                            part: part_idx,
                        };
                        if d < out.min_distance {
                            out.min_distance = d;
                            out.closest = Some(pair);
                        }
                        if out.link_closest[link].is_none_or(|l| d < l.distance) {
                            out.link_closest[link] = Some(pair);
                        }
                    }
                    let jac = self.model.point_jacobian(&self.poses, link, &sep.point_a);
                    let n = sep.normal;
                    let v_h = part.velocity_at(sep.t_b);
                    let grad = n.transpose() * jac; // ∂ḋ/∂u, 1×6
                    let d_dot = (grad * self.u_prev)[0] - n.dot(&v_h);
                    let phi = p.d_min * p.d_min - d * d.abs() - p.k_phi * d_dot;
                    out.phi_max = out.phi_max.max(phi);
                    if link == 0 || grad.norm() < 1e-12 {
                        continue; // nothing the joints can do about this pair
                    }
                    let gain = 2.0 * d.abs() * dt + p.k_phi;
                    let row = -gain * grad;
                    let rhs = if phi >= 0.0 {
                        -p.eta * dt - p.k_phi * d_dot - gain * n.dot(&v_h)
                    } else {
                        // φ(t+dt) ≤ 0 ⇔ −gain·ḋ(u) ≤ d·|d| − d_min²
                        d * d.abs() - p.d_min * p.d_min - gain * n.dot(&v_h)
                    };
                    if worst.is_none_or(|(wp, _)| phi > wp) {
                        worst = Some((phi, row));
                    }
                    if n_cand < MAX_CANDIDATES {
                        let used = phi >= 0.0 || violates(&row, rhs, u_ref);
                        self.candidates[n_cand] = Candidate {
                            phi,
                            row,
                            rhs,
                            used,
                        };
                        n_cand += 1;
                    }
                }
            }
        }
        // Round 1: the required rows and the safe-set rows u_ref would break. Round 2: if the
        // command then breaks another safe-set row, add it and solve again (if that is
        // infeasible, round 1's command stands: it meets every required row).
        let mut u = None;
        for round in 0..2 {
            let cands = &mut self.candidates[..n_cand];
            let n_used = cands.iter().filter(|c| c.used).count();
            if n_used > MAX_SAFETY_ROWS {
                cands.sort_unstable_by(|a, b| {
                    (b.used, b.phi)
                        .partial_cmp(&(a.used, a.phi))
                        .unwrap_or(std::cmp::Ordering::Equal)
                });
            }
            let mut row_buf = [(Row::zeros(), 0.0); MAX_SAFETY_ROWS];
            let mut k = 0;
            for c in cands.iter().filter(|c| c.used).take(MAX_SAFETY_ROWS) {
                row_buf[k] = (c.row, c.rhs);
                k += 1;
            }
            let solved = self.solve_rows(&row_buf[..k], u_ref, &lo, &hi);
            if round == 0 || solved.is_some() {
                out.active = k;
                u = solved;
            }
            let Some(cmd) = u else { break };
            let mut added = false;
            for c in self.candidates[..n_cand].iter_mut().filter(|c| !c.used) {
                if violates(&c.row, c.rhs, &cmd) {
                    c.used = true;
                    added = true;
                }
            }
            if !added {
                break;
            }
        }
        out.u = match u {
            Some(u) => u,
            None => {
                out.fallback = true;
                self.retreat(worst.map(|w| w.1), &lo, &hi)
            }
        };
        out.intervened = (out.u - u_ref).amax() > 1e-9;
        out.qp_iterations = self.qp_iterations;
        out.active_set_steps = self.active_set_steps;
        self.u_prev = out.u;
        out
    }

    /// The projection onto `rows` and the bounds; `None` when no command meets them.
    fn solve_rows(
        &mut self,
        rows: &[(Row, f64)],
        u_ref: &JointVector,
        lo: &JointVector,
        hi: &JointVector,
    ) -> Option<JointVector> {
        let in_box =
            |u: &JointVector| (0..DOF).all(|j| u[j] >= lo[j] - 1e-12 && u[j] <= hi[j] + 1e-12);
        let satisfies =
            |u: &JointVector| in_box(u) && rows.iter().all(|(l, s)| !violates(l, *s, u));
        let clamp = |u: JointVector| JointVector::from_fn(|j, _| u[j].clamp(lo[j], hi[j]));
        if satisfies(u_ref) {
            Some(*u_ref)
        } else if rows.is_empty() && self.diagonal_q {
            // With a diagonal Q and no safety row the projection is the box clamp.
            Some(clamp(*u_ref))
        } else {
            // The projection onto one violated row in closed form (the common case) optimises
            // a relaxation of the QP: if it also meets every row and bound, it is the optimum.
            for (l, s) in rows {
                if violates(l, *s, u_ref) {
                    let cand = closed_form(u_ref, l, *s, &self.q_inv);
                    if satisfies(&cand) {
                        return Some(cand);
                    }
                }
            }
            // The exact dual active-set method; clarabel only when it declines.
            match self.active_set.solve(u_ref, lo, hi, rows) {
                ActiveSetOutcome::Solved { u, steps } => {
                    self.active_set_steps += steps;
                    // Bounds are met to 1e-10 relative: the clamp makes them exact.
                    let u = clamp(u);
                    if satisfies(&u) {
                        return Some(u);
                    }
                }
                ActiveSetOutcome::Infeasible { steps } => {
                    self.active_set_steps += steps;
                    return None;
                }
                ActiveSetOutcome::Failed { steps, .. } => self.active_set_steps += steps,
            }
            // The interior-point solution may sit a hair outside a bound: clamping it makes the
            // limits exact, and the rows are re-checked on the clamped command.
            let solution = self.qp.solve(u_ref, lo, hi, rows);
            self.qp_iterations += self.qp.last_iterations();
            solution.map(clamp).filter(&satisfies)
        }
    }

    /// Fallback: move along the distance gradient of the most critical pair (the direction
    /// `−Lᵀ ∝ Jᵀn`) at `retreat_scale` of the velocity limits, clamped to the bounds; stop
    /// (the bounded zero command) when there is no gradient.
    fn retreat(&self, worst: Option<Row>, lo: &JointVector, hi: &JointVector) -> JointVector {
        let lim = self.model.limits();
        let mut u = JointVector::zeros();
        if let Some(row) = worst {
            let g = -row.transpose();
            let mut scale = f64::INFINITY;
            for j in 0..DOF {
                if g[j].abs() > 1e-12 {
                    scale = scale.min(self.params.retreat_scale * lim.velocity[j] / g[j].abs());
                }
            }
            if scale.is_finite() {
                u = g * scale;
            }
        }
        JointVector::from_fn(|j, _| u[j].clamp(lo[j], hi[j]))
    }
}

/// Whether `u` breaks the row `L u ≤ S` (with a relative tolerance for the solver's accuracy).
fn violates(l: &Row, s: f64, u: &JointVector) -> bool {
    (l * u)[0] > s + 1e-7 * (1.0 + s.abs())
}

/// The single-constraint projection in closed form (notes §2.4):
/// `u* = u_ref − Q⁻¹Lᵀ · max(0, L·u_ref − S) / (L·Q⁻¹·Lᵀ)`.
pub(crate) fn closed_form(
    u_ref: &JointVector,
    l: &Row,
    s: f64,
    q_inv: &SMatrix<f64, DOF, DOF>,
) -> JointVector {
    let excess = ((l * u_ref)[0] - s).max(0.0);
    let qil = q_inv * l.transpose();
    let den = (l * qil)[0];
    if den <= 0.0 {
        return *u_ref;
    }
    u_ref - qil * (excess / den)
}

#[cfg(test)]
mod tests;
