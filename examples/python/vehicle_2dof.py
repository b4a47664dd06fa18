"""The seed's 2-DOF vehicle in Python, coupled to `railtrack serve` over iceoryx2.

    pip install iceoryx2==0.10.0
    railtrack scenario show > scenario.toml          # the server's scenario, fully resolved
    railtrack serve --instance py &
    python3 examples/python/vehicle_2dof.py --instance py --scenario scenario.toml --out py.csv --shutdown

Exact (compliance) coupling, one exchange per step: every answer carries the rail's free
displacement and compliance of the next step; the vehicle integrates itself with the server's
scheme (Wilson-θ or Newmark, collocated at t + θΔt as PROTOCOL.md says), solves the contact law
and sends the force. The CSV has the columns and time stamps of `railtrack run`.
"""

import argparse
import math
import sys
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import railtrack_cosim as rc  # noqa: E402

G = 9.81


def step_coefficients(integrator, theta, dt):
    """The scheme's constants (same form as railtrack::solver::StepCoefficients)."""
    if integrator == "wilson-theta":
        tau = theta * dt
        a0, a1 = 6.0 / tau**2, 3.0 / tau
        a2, a3 = 2.0 * a1, tau / 2.0
        return dict(th=theta, km=a0, kc=a1, p=(a0, a2, 2.0), q=(a1, 2.0, a3),
                    b=(a0 / theta, -a2 / theta, 1.0 - 3.0 / theta), c=(dt / 2, dt / 2),
                    e0=0.0, d=(dt, dt * dt / 3.0, dt * dt / 6.0))
    beta, gamma = 0.25, 0.5
    a0, a1, a2 = 1 / (beta * dt * dt), gamma / (beta * dt), 1 / (beta * dt)
    a3, a4, a5 = 1 / (2 * beta) - 1, gamma / beta - 1, dt / 2 * (gamma / beta - 2)
    return dict(th=1.0, km=a0, kc=a1, p=(a0, a2, a3), q=(a1, a4, a5), b=(a0, -a2, -a3),
                c=(dt * (1 - gamma), dt * gamma), e0=1.0, d=(0.0, 0.0, 0.0))


class Vehicle:
    """m_s z̈_s + c (ż_s − ż_u) + k (z_s − z_u) = m_s g;  m_u z̈_u − … = m_u g − Q."""

    def __init__(self, v, c):
        self.ms, self.mu = v["sprung_mass_kg"], v["unsprung_mass_kg"]
        self.k, self.cs = v["suspension_stiffness_n_m"], v["suspension_damping_ns_m"]
        self.c = c
        kd = self.k + c["kc"] * self.cs
        k00, k01, k11 = kd + c["km"] * self.ms, -kd, kd + c["km"] * self.mu
        det = k00 * k11 - k01 * k01
        self.kinv = ((k11 / det, -k01 / det), (-k01 / det, k00 / det))
        self.free = (0.0, 0.0)

    def static(self, z_u):
        self.u = [z_u + self.ms * G / self.k, z_u]
        self.v = [0.0, 0.0]
        self.a = [0.0, 0.0]

    def begin(self):
        c = self.c
        p = [c["p"][0] * self.u[i] + c["p"][1] * self.v[i] + c["p"][2] * self.a[i] for i in (0, 1)]
        q = [c["q"][0] * self.u[i] + c["q"][1] * self.v[i] + c["q"][2] * self.a[i] for i in (0, 1)]
        r0 = self.ms * G + self.ms * p[0] + self.cs * (q[0] - q[1])
        r1 = self.mu * G + self.mu * p[1] + self.cs * (q[1] - q[0])
        ki = self.kinv
        self.free = (ki[0][0] * r0 + ki[0][1] * r1, ki[1][0] * r0 + ki[1][1] * r1)
        return self.free[1], ki[1][1]

    def finish(self, force):
        c = self.c
        uc = (self.free[0] - self.kinv[0][1] * force, self.free[1] - self.kinv[1][1] * force)
        for i in (0, 1):
            du = uc[i] - self.u[i]
            a1 = c["b"][0] * du + c["b"][1] * self.v[i] + c["b"][2] * self.a[i]
            v1 = self.v[i] + c["c"][0] * self.a[i] + c["c"][1] * a1
            u1 = (self.u[i] + c["e0"] * du + c["d"][0] * self.v[i] + c["d"][1] * self.a[i]
                  + c["d"][2] * a1)
            self.u[i], self.v[i], self.a[i] = u1, v1, a1


class Law:
    def __init__(self, contact):
        self.model = contact["model"]
        self.k, self.g = contact["linear_stiffness_n_m"], contact["hertz_g"]

    def force(self, delta):
        if delta <= 0.0:
            return 0.0
        return self.k * delta if self.model == "linear" else (delta / self.g) ** 1.5

    def penetration(self, q):
        if q <= 0.0:
            return 0.0
        return q / self.k if self.model == "linear" else self.g * q ** (2.0 / 3.0)

    def solve(self, d, a, q0):
        """Q = f(d − a Q) for one wheel (a > 0): unique root, bracketed in [0, f(d)]."""
        if d <= 0.0:
            return 0.0
        if self.model == "linear":
            return self.k * d / (1.0 + self.k * a)
        lo, hi = 0.0, self.force(d)
        q = min(max(q0, lo), hi)
        for _ in range(100):
            delta = d - a * q
            f = self.force(delta)
            r = q - f
            if r < 0:
                lo = q
            else:
                hi = q
            slope = 1.5 * math.sqrt(max(delta, 0.0) / self.g) / self.g
            dq = -r / (1.0 + slope * a)
            qn = q + dq
            if not (lo <= qn <= hi):
                qn = 0.5 * (lo + hi)
            if abs(qn - q) <= 1e-13 * max(abs(q), 1.0) + 1e-9:
                return qn
            q = qn
        raise RuntimeError("contact Newton did not converge")


def flat_depth(x, length, radius, impact):
    if length <= 0.0:
        return 0.0
    depth = length * length / (16.0 * radius)
    c = 2.0 * math.pi * radius
    s = ((x - impact + 0.5 * c) % c) - 0.5 * c
    y = s + 0.5 * length
    if 0.0 <= y <= length:
        return 0.5 * depth * (1.0 - math.cos(2.0 * math.pi * y / length))
    return 0.0


COLUMNS = ["t_s", "wheel_x_m", "contact_force_n", "wheel_disp_m", "rail_disp_contact_m",
           "rail_disp_probe_m", "rail_vel_probe_m_s", "rail_acc_probe_m_s2",
           "sleeper_disp_probe_m", "irregularity_m"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--instance", required=True)
    ap.add_argument("--scenario", required=True, help="output of `railtrack scenario show`")
    ap.add_argument("--out", required=True)
    ap.add_argument("--speed", type=float, help="km/h (default: the scenario's highest)")
    ap.add_argument("--shutdown", action="store_true")
    args = ap.parse_args()
    s = tomllib.loads(Path(args.scenario).read_text())
    sv, veh, run = s["solver"], s["vehicle"], s["run"]
    dt = sv["dt_s"]
    speed = args.speed if args.speed else max(run["speeds_kmh"])
    if not (0.0 < speed <= 1000.0):
        sys.exit(f"--speed {speed}: must be in (0, 1000] km/h")
    c = step_coefficients(sv["integrator"], sv["theta"], dt)
    th = c["th"]
    vehicle = Vehicle(veh, c)
    law = Law(s["contact"])
    fl = s["irregularity"]["wheel_flat"]
    radius = veh["wheel_radius_m"]
    impact = fl.get("impact_x_m", run["probe_x_m"])
    flat = lambda x: flat_depth(x, fl["length_m"], radius, impact)  # noqa: E731
    x0, vel = run["start_x_m"], speed / 3.6
    x_at = lambda t: x0 + vel * t  # noqa: E731
    load = (veh["sprung_mass_kg"] + veh["unsprung_mass_kg"]) * G
    steps = round(sv["duration_s"] / dt)

    client = rc.Client(args.instance)
    client.wait_for_server()
    req = rc.Request()
    req.header.kind = rc.KIND_HANDSHAKE
    req.header.flags = rc.FLAG_PREPARE_NEXT
    req.dt_s = dt
    req.n_wheels = 1
    req.coupling = rc.COUPLING_FORCE
    req.contact_model = rc.CONTACT_SCENARIO
    w = req.wheels[0]
    w.x_end_m, w.static_load_n, w.radius_m, w.next_x_m = x0, load, radius, x_at(th * dt)
    r = client.exchange(req)
    if r.header.status != rc.STATUS_OK:
        raise rc.Refused(f"handshake: status {r.header.status}: {r.message_text()}")
    if abs(r.theta - th) > 1e-15:
        sys.exit(f"server collocates at θ = {r.theta}, this vehicle at {th}: use the server's scenario")
    length = r.track_length_m
    vehicle.static(r.wheels[0].rail_disp_m + flat(x0) + law.penetration(load))

    rows = []

    def row(t, r):
        x = x_at(t)
        wr = r.wheels[0].rail_disp_m
        irr = flat(x)
        p = r.probes[0]
        z = vehicle.u[1]
        rows.append((t, x, law.force(z - wr - irr), z, wr, p.rail_disp_m, p.rail_vel_m_s,
                     p.rail_acc_m_s2, p.sleeper_disp_m, irr))

    row(0.0, r)
    w_free, h = r.wheels[0].next_w_free_m, r.next_compliance[0]
    q = load
    req.header.kind = rc.KIND_STEP
    for k in range(steps):
        t = k * dt
        x_c = x_at(t + th * dt)
        if not (0.0 <= x_c <= length):
            break
        t1 = (k + 1) * dt
        z_free, h_v = vehicle.begin()
        q = law.solve(z_free - w_free - flat(x_c), h + h_v, q)
        vehicle.finish(q)
        nx = x_at(t1 + th * dt)
        prepare = nx <= length and k + 1 < steps
        req.header.step_index, req.header.time_s = k, t
        req.header.flags = rc.FLAG_PREPARE_NEXT if prepare else 0
        w = req.wheels[0]
        w.x_m, w.x_end_m, w.force_n, w.next_x_m = x_c, x_at(t1), q, nx
        r = client.exchange(req)
        if r.header.status != rc.STATUS_OK:
            raise rc.Refused(f"step {k}: status {r.header.status}: {r.message_text()}")
        row(t1, r)
        w_free, h = r.wheels[0].next_w_free_m, r.next_compliance[0]
    if args.shutdown:
        bye = rc.Request()
        bye.header.kind = rc.KIND_SHUTDOWN
        client.exchange(bye)
    with open(args.out, "w") as f:
        f.write(",".join(COLUMNS) + "\n")
        for rw in rows:
            f.write(",".join(repr(v) for v in rw) + "\n")
    qmax = max(rw[2] for rw in rows)
    print(f"{len(rows) - 1} steps at {speed} km/h: max contact force {qmax / 1e3:.1f} kN; wrote {args.out}")


if __name__ == "__main__":
    main()
