#!/usr/bin/env python3
"""Solve the CFS benchmark problem with SciPy's SLSQP, a general-purpose NLP solver.

Called by `cargo bench -p serocs-control --bench planners` with the path of a JSON problem
file the bench wrote (the same horizon, cost, limits, obstacles and human occupancy the CFS
planner was given, plus the CFS solution). Prints one JSON object: SLSQP's time, cost and
constraint violation, and this script's own evaluation of the CFS solution (cost and
violation), which cross-checks that both solvers see the same problem.

Everything is recomputed here independently of the Rust code: the kinematics from the URDF
(xml.etree), capsule distances (segment–segment, Ericson's clamping), Jacobians, the cost.
The table is a slab whose top is the plane z = top (the capsules stay over its interior in this
problem), so its distance is exact: min endpoint height − radius − top.

Needs numpy and scipy: see docs/performance.md for the venv under .peers/.
"""
import json
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np
from scipy.optimize import minimize


def rpy_matrix(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def transform(xyz, rpy):
    t = np.eye(4)
    t[:3, :3] = rpy_matrix(*rpy)
    t[:3, 3] = xyz
    return t


def axis_angle(axis, angle):
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    r = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)
    t = np.eye(4)
    t[:3, :3] = r
    return t


def floats(s, default):
    return np.array([float(v) for v in s.split()]) if s else np.array(default, float)


class Robot:
    """A serial revolute chain read from URDF (the same convention as serocs' RobotModel)."""

    def __init__(self, path):
        root = ET.parse(path).getroot()
        joints = {j.find("parent").get("link"): j for j in root.findall("joint")
                  if j.get("type") in ("revolute", "continuous")}
        links = {l.get("name"): l for l in root.findall("link")}
        children = {j.find("child").get("link") for j in root.findall("joint")}
        link = next(n for n in links if n not in children)
        self.origins, self.axes, self.capsules = [], [], []
        chain = [link]
        while link in joints:
            j = joints[link]
            o = j.find("origin")
            self.origins.append(transform(floats(o.get("xyz"), [0, 0, 0]), floats(o.get("rpy"), [0, 0, 0])))
            self.axes.append(floats(j.find("axis").get("xyz"), [1, 0, 0]))
            link = j.find("child").get("link")
            chain.append(link)
        for idx, name in enumerate(chain):
            for col in links[name].findall("collision"):
                o = col.find("origin")
                t = transform(floats(o.get("xyz") if o is not None else None, [0, 0, 0]),
                              floats(o.get("rpy") if o is not None else None, [0, 0, 0]))
                g = col.find("geometry")[0]
                r = float(g.get("radius"))
                half = 0.5 * float(g.get("length", 0.0))
                a = (t @ np.array([0, 0, -half, 1]))[:3]
                b = (t @ np.array([0, 0, half, 1]))[:3]
                self.capsules.append((idx, a, b, r))

    def fk(self, q):
        t = np.eye(4)
        frames, axes, origins = [t], [], []
        for i, qi in enumerate(q):
            jf = t @ self.origins[i]
            axes.append(jf[:3, :3] @ (self.axes[i] / np.linalg.norm(self.axes[i])))
            origins.append(jf[:3, 3])
            t = jf @ axis_angle(self.axes[i], qi)
            frames.append(t)
        caps = [(l, (frames[l] @ np.append(a, 1))[:3], (frames[l] @ np.append(b, 1))[:3], r)
                for (l, a, b, r) in self.capsules]
        return caps, axes, origins

    @staticmethod
    def point_jacobian(axes, origins, link, p):
        jac = np.zeros((3, len(axes)))
        for j in range(link):
            jac[:, j] = np.cross(axes[j], p - origins[j])
        return jac


def closest_segment_segment(p1, q1, p2, q2):
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    eps = 1e-15
    if a <= eps and e <= eps:
        return p1, p2
    if a <= eps:
        s, t = 0.0, np.clip(f / e, 0, 1)
    else:
        c = d1 @ r
        if e <= eps:
            s, t = np.clip(-c / a, 0, 1), 0.0
        else:
            b = d1 @ d2
            den = a * e - b * b
            s = np.clip((b * f - c * e) / den, 0, 1) if den > eps else 0.0
            t = (b * s + f) / e
            if t < 0:
                t, s = 0.0, np.clip(-c / a, 0, 1)
            elif t > 1:
                t, s = 1.0, np.clip((b - c) / a, 0, 1)
    return p1 + d1 * s, p2 + d2 * t


class Problem:
    def __init__(self, spec):
        self.robot = Robot(spec["urdf"])
        self.h, self.dt = spec["horizon"], spec["dt"]
        self.w = spec["weights"]
        self.q0, self.qd0, self.goal = (np.array(spec[k]) for k in ("q0", "qd0", "goal"))
        self.lower, self.upper = np.array(spec["lower"]), np.array(spec["upper"])
        self.vstep = np.array(spec["velocity"]) * spec["velocity_scale"] * self.dt
        self.humans = spec["human_parts"]  # per step: list of [a, b, radius]
        self.human_clearance = spec["human_clearance"]  # per step
        self.table_top = spec["table_top"]
        self.static_clearance = spec["static_clearance"]
        h, dt = self.h, self.dt
        # Q_ext = E x + C: rows q_{-1}, q_0, q_1..q_H, q_{H+1} = q_H.
        self.E = np.zeros((h + 3, h))
        self.E[2:h + 2, :] = np.eye(h)
        self.E[h + 2, h - 1] = 1.0
        self.C = np.zeros((h + 3, 6))
        self.C[0] = self.q0 - dt * self.qd0
        self.C[1] = self.q0
        self.Dv = (np.eye(h + 3)[2:h + 2] - np.eye(h + 3)[1:h + 1]) / dt
        self.Da = (np.eye(h + 3)[2:h + 3] - 2 * np.eye(h + 3)[1:h + 2] + np.eye(h + 3)[0:h + 1]) / dt**2

    def cost(self, x):
        X = x.reshape(self.h, 6)
        w, h = self.w, self.h
        Q = self.E @ X + self.C
        rg, rt = X - self.goal, X[-1] - self.goal
        rv, ra = self.Dv @ Q, self.Da @ Q
        f = (w["goal"] / h * np.sum(rg**2) + w["terminal"] * np.sum(rt**2)
             + w["vel"] / h * np.sum(rv**2) + w["acc"] / h * np.sum(ra**2))
        g = 2 * w["goal"] / h * rg
        g[-1] += 2 * w["terminal"] * rt
        g += 2 * w["vel"] / h * self.E.T @ (self.Dv.T @ rv) + 2 * w["acc"] / h * self.E.T @ (self.Da.T @ ra)
        return f, g.ravel()

    def distances(self, x):
        """All (step, link, obstacle) clearances d − c and their gradients."""
        X = x.reshape(self.h, 6)
        vals, rows = [], []
        for s in range(self.h):
            caps, axes, origins = self.robot.fk(X[s])
            for (link, a, b, r) in caps:
                if link == 0:
                    continue
                # Table slab.
                p = a if a[2] <= b[2] else b
                jac = self.robot.point_jacobian(axes, origins, link, p)
                vals.append(p[2] - r - self.table_top - self.static_clearance)
                row = np.zeros(6 * self.h)
                row[6 * s:6 * s + 6] = jac[2]
                rows.append(row)
                for (ha, hb, hr) in self.humans[s]:
                    pr, ph = closest_segment_segment(a, b, np.array(ha), np.array(hb))
                    diff = pr - ph
                    dist = np.linalg.norm(diff)
                    n = diff / dist if dist > 1e-12 else np.array([0, 0, 1.0])
                    jac = self.robot.point_jacobian(axes, origins, link, pr)
                    vals.append(dist - r - hr - self.human_clearance[s])
                    row = np.zeros(6 * self.h)
                    row[6 * s:6 * s + 6] = n @ jac
                    rows.append(row)
        return np.array(vals), np.array(rows)

    def velocity_rows(self):
        n = 6 * self.h
        A = np.zeros((2 * n, n))
        b = np.zeros(2 * n)
        for s in range(self.h):
            for j in range(6):
                i = 6 * s + j
                A[i, i], A[n + i, i] = -1.0, 1.0  # vstep − (x_s − x_{s−1}) ≥ 0 and vstep + (…) ≥ 0
                b[i] = b[n + i] = self.vstep[j]
                if s == 0:
                    b[i] += self.q0[j]
                    b[n + i] -= self.q0[j]
                else:
                    A[i, i - 6], A[n + i, i - 6] = 1.0, -1.0
        return A, b

    def max_violation(self, x):
        d, _ = self.distances(x)
        A, b = self.velocity_rows()
        lin = A @ x + b
        lo = np.tile(self.lower, self.h) - x
        hi = x - np.tile(self.upper, self.h)
        return float(max(0.0, -d.min(), -lin.min(), lo.max(), hi.max()))


def main():
    spec = json.load(open(sys.argv[1]))
    prob = Problem(spec)
    A, b = prob.velocity_rows()
    cons = [
        {"type": "ineq", "fun": lambda x: prob.distances(x)[0], "jac": lambda x: prob.distances(x)[1]},
        {"type": "ineq", "fun": lambda x: A @ x + b, "jac": lambda x: A},
    ]
    bounds = list(zip(np.tile(prob.lower, prob.h), np.tile(prob.upper, prob.h)))
    x0 = np.array(spec["x0"])
    runs = int(spec.get("repeats", 1))
    times, res = [], None
    for _ in range(runs):
        start = time.perf_counter()
        res = minimize(lambda x: prob.cost(x), x0, jac=True, method="SLSQP", bounds=bounds,
                       constraints=cons, options={"maxiter": 200, "ftol": 1e-9})
        times.append(time.perf_counter() - start)
    cfs_x = np.array(spec["cfs_x"])
    print(json.dumps({
        "horizon": prob.h,
        "slsqp_time_s": float(np.median(times)),
        "slsqp_cost": float(prob.cost(res.x)[0]),
        "slsqp_iterations": int(res.nit),
        "slsqp_success": bool(res.success),
        "slsqp_message": str(res.message),
        "slsqp_max_violation": prob.max_violation(res.x),
        "cfs_cost_python": float(prob.cost(cfs_x)[0]),
        "cfs_max_violation_python": prob.max_violation(cfs_x),
        "x0_cost_python": float(prob.cost(x0)[0]),
    }))


if __name__ == "__main__":
    main()
