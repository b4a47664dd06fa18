"""A railway car built in Exudyn (rigid bodies and spring-dampers) on a railtrack track: one
exchange per step, exact through the compliance, with Exudyn's generalized-α.

    pip install exudyn==1.13.6 ./python
    python3 examples/exudyn/vehicle_exudyn.py --set vehicle.kind=half-car \\
        --set run.start_x_m=30 --out exudyn.csv                               # embedded track
    railtrack serve --instance mbs --set track.rails=2 --set solver.integrator=generalized-alpha &
    python3 examples/exudyn/vehicle_exudyn.py --instance mbs --set vehicle.kind=full-car \\
        --set track.rails=2 --set run.start_x_m=30 --out exudyn.csv --shutdown

(The car's last wheelset is 17 m behind its first: `run.start_x_m` must leave it on the track.
`solver.integrator = "generalized-alpha"` and `solver.alpha_variant = "arnold-bruls"` are set
here for the embedded track; a server must be started with the first, and the second makes its
reported rail accelerations those of Exudyn's form.)

The car is the scenario's `vehicle.kind`:
- `half-car` (one rail): car body bounce and pitch, two bogies' bounce and pitch, four
  wheelsets' bounce;
- `full-car` (two rails): the same plus the roll of the car body, of the bogies and of the
  wheelsets, eight wheels.

Each body is an Exudyn `ObjectRigidBody` on a `NodeRigidBodyRxyz` node, the DOFs it does not
have held by `CoordinateConstraint`s; the primary (axle box) and secondary (bogie side)
suspensions are `CartesianSpringDamper`s acting vertically. The frame has x along the track in
the direction of travel, z downwards (the sign of railtrack's displacements and loads) and y
towards rail 0. The wheel–rail contact is one `ObjectGenericODE2` on the four wheelset nodes
whose force and Jacobian come from Python: for the step's rail `w = w_free + H Q` (the track's
answer, `next_w_free_m` and `next_compliance`), it solves the contact law of every wheel
together, `Q_j = f(u_j − w_j − r_j)`, inside Exudyn's Newton iteration. After each step the
forces go to the track (force coupling), whose answer prepares the next step. Exudyn's
generalized-α (Arnold & Brüls) and railtrack's `solver.integrator = "generalized-alpha"` with
the same ρ∞ (either `solver.alpha_variant`) move displacements and forces identically, so the coupled run is the in-process
run of the built-in car up to round-off and the small-angle terms of the rigid bodies.

The car starts in static equilibrium on the statically deflected track, as railtrack's own run:
the wheel loads are iterated on the track's static answer (the four-point bogies make them
depend on the rail), each time with Exudyn's static solver and the wheelsets held.
"""

import math
import sys
import time
from pathlib import Path

import numpy as np

import exudyn as exu
from exudyn.itemInterface import (CartesianSpringDamper, CoordinateConstraint, Force,
                                  MarkerBodyPosition, MarkerNodeCoordinate, MarkerNodeRigid,
                                  NodePointGround, NodeRigidBodyRxyz, ObjectGenericODE2,
                                  ObjectRigidBody)

import railtrack

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))
from vehicle_model import G, Law, client_arguments, flat_depth, scenario_of  # noqa: E402

# Coordinates of a Rxyz node: x, y, z, then the rotations about x (roll), y (pitch), z (yaw).
X, Y, Z, ROLL, PITCH, YAW = range(6)


def layout(veh):
    """The car's bodies and suspensions from the scenario's `vehicle` table."""
    kind = veh["kind"]
    if kind == "half-car":
        h = veh["half_car"]
        return dict(rails=1, mc=h["car_body_mass_kg"], jc=(h["car_body_pitch_inertia_kg_m2"],) * 2,
                    mt=h["bogie_mass_kg"], jt=(h["bogie_pitch_inertia_kg_m2"],) * 2,
                    mw=h["wheelset_mass_kg"], jw=1.0,
                    k1=h["primary_stiffness_n_m"], c1=h["primary_damping_ns_m"],
                    k2=h["secondary_stiffness_n_m"], c2=h["secondary_damping_ns_m"],
                    lc=h["bogie_pivot_half_distance_m"], lt=h["wheelbase_m"] / 2,
                    yp=0.0, ys=0.0, b=0.0)
    if kind == "full-car":
        f = veh["full_car"]
        return dict(rails=2, mc=f["car_body_mass_kg"],
                    jc=(f["car_body_roll_inertia_kg_m2"], f["car_body_pitch_inertia_kg_m2"]),
                    mt=f["bogie_mass_kg"],
                    jt=(f["bogie_roll_inertia_kg_m2"], f["bogie_pitch_inertia_kg_m2"]),
                    mw=f["wheelset_mass_kg"], jw=f["wheelset_roll_inertia_kg_m2"],
                    k1=f["primary_stiffness_n_m"], c1=f["primary_damping_ns_m"],
                    k2=f["secondary_stiffness_n_m"], c2=f["secondary_damping_ns_m"],
                    lc=f["bogie_pivot_half_distance_m"], lt=f["wheelbase_m"] / 2,
                    yp=f["primary_lateral_half_spacing_m"],
                    ys=f["secondary_lateral_half_spacing_m"], b=f["wheel_contact_spacing_m"])
    raise SystemExit(f"vehicle.kind = {kind!r}: this example builds \"half-car\" or \"full-car\"")


class Car:
    """The car in one Exudyn system; wheels in railtrack's order (wheelset 1 first; on two
    rails rail 0 then rail 1 of each wheelset)."""

    def __init__(self, p, rho_infinity, dt_s, steps):
        self.p, self.rails = p, p["rails"]
        two = self.rails == 2
        lc, lt = p["lc"], p["lt"]
        self.SC = exu.SystemContainer()
        mbs = self.mbs = self.SC.AddSystem()
        ground = mbs.AddNode(NodePointGround())
        self.ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))

        def body(x, mass, j_roll, j_pitch, free):
            n = mbs.AddNode(NodeRigidBodyRxyz(referenceCoordinates=[x, 0, 0, 0, 0, 0]))
            b = mbs.AddObject(ObjectRigidBody(nodeNumber=n, mass=mass,
                                              inertia=[j_roll, j_pitch, j_pitch, 0, 0, 0]))
            mbs.AddLoad(Force(markerNumber=mbs.AddMarker(MarkerNodeRigid(nodeNumber=n)),
                              loadVector=[0, 0, mass * G]))
            for c in range(6):
                if c not in free:
                    m = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=n, coordinate=c))
                    mbs.AddObject(CoordinateConstraint(markerNumbers=[self.ground, m]))
            return n, b

        def spring(b0, at0, b1, at1, k, c):
            m0 = mbs.AddMarker(MarkerBodyPosition(bodyNumber=b0, localPosition=at0))
            m1 = mbs.AddMarker(MarkerBodyPosition(bodyNumber=b1, localPosition=at1))
            mbs.AddObject(CartesianSpringDamper(markerNumbers=[m0, m1], stiffness=[0, 0, k],
                                                damping=[0, 0, c]))

        rot = (ROLL, PITCH) if two else (PITCH,)
        self.nodes = []
        _, car = body(0.0, p["mc"], *p["jc"], (Z, *rot))
        sides = (1.0, -1.0) if two else (0.0,)
        self.wheelsets = []
        for xb in (lc, -lc):
            nt, bogie = body(xb, p["mt"], *p["jt"], (Z, *rot))
            for s in sides:
                spring(car, [xb, s * p["ys"], 0], bogie, [0, s * p["ys"], 0], p["k2"], p["c2"])
            for xw in (lt, -lt):
                nw, ws = body(xb + xw, p["mw"], p["jw"], 1.0, (Z, ROLL) if two else (Z,))
                self.wheelsets.append(nw)
                for s in sides:
                    spring(bogie, [xw, s * p["yp"], 0], ws, [0, s * p["yp"], 0],
                           p["k1"], p["c1"])
        self.nodes = list(range(mbs.systemData.NumberOfNodes()))
        # The wheels: u_j = z + y_j φ of their wheelset's coordinates (y_j = ±b/2 on two rails).
        m = 4 * self.rails
        self.n_wheels = m
        self.G = np.zeros((m, 6 * 4))
        for w in range(4):
            for r in range(self.rails):
                j = self.rails * w + r
                self.G[j, 6 * w + Z] = 1.0
                if two:
                    self.G[j, 6 * w + ROLL] = p["b"] / 2 if r == 0 else -p["b"] / 2
        self.offsets = [lc + lt - a for a in (lc + lt, lc - lt, -lc + lt, -lc - lt)
                        for _ in range(self.rails)]
        # Static: the wheelsets held at given wheel displacements by constraints.
        self.hold = []
        for w, n in enumerate(self.wheelsets):
            for c in ((Z, ROLL) if two else (Z,)):
                mk = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=n, coordinate=c))
                self.hold.append(mbs.AddObject(CoordinateConstraint(
                    markerNumbers=[self.ground, mk], activeConnector=False)))
        self.contact_on = False
        self.static_q = np.zeros(m)
        self.step_w_free = np.zeros(m)
        self.step_h = np.zeros((m, m))
        self.step_r = np.zeros(m)
        self.u0 = np.zeros(m)  # wheel displacement at zero coordinates (none: absolute)
        self.q_guess = np.zeros(m)
        self.law = None
        self.contact = mbs.AddObject(ObjectGenericODE2(
            nodeNumbers=self.wheelsets, massMatrix=np.zeros((24, 24)),
            forceUserFunction=self._force, jacobianUserFunction=self._jacobian))
        mbs.Assemble()
        ss = self.settings = exu.SimulationSettings()
        ti = ss.timeIntegration
        ti.numberOfSteps, ti.endTime = steps, steps * dt_s
        ti.adaptiveStep = False
        ti.generalizedAlpha.spectralRadius = rho_infinity
        ti.generalizedAlpha.computeInitialAccelerations = True
        ti.newton.useModifiedNewton = False
        ti.newton.relativeTolerance = 1e-12
        ti.newton.absoluteTolerance = 1e-9
        ti.verboseMode = 0
        ss.solution.file.write = False
        ss.show.computationTime = False
        ss.staticSolver.newton.relativeTolerance = 1e-14
        ss.staticSolver.newton.absoluteTolerance = 1e-12
        ss.staticSolver.verboseMode = 0
        ss.linearSolver.solverType = exu.LinearSolverType.EXUdense

    # -- the contact element -------------------------------------------------------------
    def wheel_disp(self, q):
        return self.G @ np.asarray(q)

    def _solve(self, u):
        """Q with Q_j = f(u_j − w_free_j − (H Q)_j − r_j), and dQ/du."""
        law, h = self.law, self.step_h
        d = u - self.step_w_free - self.step_r
        q = self.q_guess.copy()
        for _ in range(60):
            delta = d - h @ q
            f = np.array([law.force(x) for x in delta])
            s = np.array([law.slope(x) for x in delta])
            jac = np.eye(len(q)) + s[:, None] * h
            dq = np.linalg.solve(jac, f - q)
            q += dq
            if np.max(np.abs(dq)) <= 1e-15 * max(np.max(np.abs(q)), 1.0):
                break
        delta = d - h @ q
        s = np.array([law.slope(x) for x in delta])
        dqdu = np.linalg.solve(np.eye(len(q)) + s[:, None] * h, np.diag(s))
        self.q_guess = q
        return q, dqdu

    def _force(self, mbs, t, item, q, q_t):
        if not self.contact_on:
            return -self.G.T @ self.static_q
        f, _ = self._solve(self.wheel_disp(q))
        return -self.G.T @ f

    def _jacobian(self, mbs, t, item, q, q_t, f_ode2, f_ode2_t):
        if not self.contact_on:
            return np.zeros((24, 24))
        _, dqdu = self._solve(self.wheel_disp(q))
        return f_ode2 * (self.G.T @ dqdu @ self.G)

    def contact_forces(self):
        return self._solve(self.wheel_disp(self.wheelset_coordinates()))[0]

    def wheelset_coordinates(self):
        return np.concatenate([self.mbs.GetNodeOutput(n, exu.OutputVariableType.Coordinates)
                               for n in self.wheelsets])

    # -- statics -------------------------------------------------------------------------
    def static(self, u_w):
        """Static equilibrium with the wheels at `u_w` (m): sets the initial state, returns the
        wheel loads (N)."""
        mbs, two = self.mbs, self.rails == 2
        k = 0
        for w in range(4):
            u = u_w[self.rails * w:self.rails * (w + 1)]
            vals = ((u[0] + u[1]) / 2, (u[0] - u[1]) / self.p["b"]) if two else (u[0],)
            for v in vals:
                mbs.SetObjectParameter(self.hold[k], "offset", float(v))
                mbs.SetObjectParameter(self.hold[k], "activeConnector", True)
                k += 1
        self.contact_on = False
        self.static_q = np.zeros(self.n_wheels)
        exu.SolveStatic(mbs, self.settings)
        # The holding constraints' reactions: a force on z, a moment on the roll.
        loads = np.zeros(self.n_wheels)
        k = 0
        for w in range(4):
            # (a constraint's force is its Lagrange multiplier: minus the load it carries)
            fz = -mbs.GetObjectOutput(self.hold[k], exu.OutputVariableType.Force)
            if two:
                mx = -mbs.GetObjectOutput(self.hold[k + 1], exu.OutputVariableType.Force)
                b = self.p["b"]
                loads[2 * w], loads[2 * w + 1] = fz / 2 + mx / b, fz / 2 - mx / b
                k += 2
            else:
                loads[w] = fz
                k += 1
        for c in self.hold:
            mbs.SetObjectParameter(c, "activeConnector", False)
        state = mbs.systemData.GetODE2Coordinates(configuration=exu.ConfigurationType.Current)
        mbs.systemData.SetODE2Coordinates(state, configuration=exu.ConfigurationType.Initial)
        zero = np.zeros(len(state))
        mbs.systemData.SetODE2Coordinates_t(zero, configuration=exu.ConfigurationType.Initial)
        return loads


class SlopedLaw(Law):
    def slope(self, delta):
        if delta <= 0.0:
            return 0.0
        if self.model == "linear":
            return self.k
        return 1.5 * math.sqrt(delta / self.g) / self.g


def run(track, scenario, speed=None):
    """Co-simulates the scenario's car on `track` (railtrack.Track or Client). Returns
    `(t_s, forces)`: the contact force of every wheel at every step end (N, steps + 1 rows
    from t = 0) and the cost per step (s) of the Exudyn solve and of the exchange."""
    s = scenario.to_dict()
    sv, veh, rn = s["solver"], s["vehicle"], s["run"]
    if sv["integrator"] != "generalized-alpha":
        raise SystemExit(f"solver.integrator = {sv['integrator']!r}: Exudyn integrates with "
                         "generalized-alpha; set solver.integrator = \"generalized-alpha\"")
    rho, dt = sv["rho_infinity"], sv["dt_s"]
    p = layout(veh)
    steps = round(sv["duration_s"] / dt)
    car = Car(p, rho, dt, steps)
    car.law = law = SlopedLaw(s["contact"])
    m = car.n_wheels
    rails = [j % p["rails"] for j in range(m)]
    fl = s["irregularity"]["wheel_flat"]
    radius = veh["wheel_radius_m"]
    impact = fl.get("impact_x_m", rn["probe_x_m"])
    flat_wheels = set(range(p["rails"]))  # the leading wheelset

    def flat(j, x):
        return flat_depth(x, fl["length_m"], radius, impact) if j in flat_wheels else 0.0

    vel = (speed if speed else max(rn["speeds_kmh"])) / 3.6
    x0 = np.array([rn["start_x_m"] - o for o in car.offsets])

    def at(k):  # wheel positions at t = kΔt
        return x0 + vel * k * dt

    # Static equilibrium: the wheel loads on the deflected rail (fixed point, as railtrack).
    q = car.static(np.zeros(m))
    for it in range(50):
        r = track.start(at(0), q, coupling=railtrack.COUPLING_FORCE, dt_s=dt,
                        wheel_radius_m=radius, rails=rails, next_x_m=at(1))
        irr = r.rail_irregularity_m + np.array([flat(j, x) for j, x in enumerate(at(0))])
        u_w = r.rail_disp_m + irr + np.array([law.penetration(v) for v in q])
        q_new = car.static(u_w)
        change = np.max(np.abs(q_new - q))
        q = q_new
        if change <= 1e-12 * np.max(np.abs(q)):
            break
    else:
        raise SystemExit(f"static wheel loads did not converge (last change {change:e} N)")
    r = track.start(at(0), q, coupling=railtrack.COUPLING_FORCE, dt_s=dt,
                    wheel_radius_m=radius, rails=rails, next_x_m=at(1))
    ig = track.integrator()
    am, af = (2 * rho - 1) / (rho + 1), rho / (rho + 1)
    if ig["kind"] != "generalized-alpha" or abs(ig["alpha_m"] - am) > 1e-15 \
            or abs(ig["alpha_f"] - af) > 1e-15:
        raise SystemExit(f"the track integrates with {ig}; Exudyn with generalized-α, "
                         f"ρ∞ = {rho} (α_m = {am}, α_f = {af})")
    car.static_q = q.copy()
    car.q_guess = q.copy()
    forces = np.zeros((steps + 1, m))
    forces[0] = r.contact_force_n
    state = dict(k=0, prepared=r, exchange=0.0)

    def prepare(res, k):
        car.step_w_free = np.array(res.next_w_free_m)
        car.step_h = np.array(res.next_compliance).reshape(m, m)
        car.step_r = np.array(res.next_rail_irregularity_m) + np.array(
            [flat(j, x) for j, x in enumerate(at(k + 1))])

    def exchange(k, last):
        """Sends step k's forces; the answer prepares step k + 1."""
        q_k = car.contact_forces()
        t0 = time.perf_counter()
        res = track.step(at(k + 1), at(k + 1), q_k, next_x_m=None if last else at(k + 2))
        state["exchange"] += time.perf_counter() - t0
        forces[k + 1] = q_k
        if not last:
            prepare(res, k + 1)

    def pre_step(mbs, t):
        k = state["k"]
        if k == 0:
            prepare(state["prepared"], 0)
            car.contact_on = True
        else:
            exchange(k - 1, last=False)
        state["k"] = k + 1
        return True

    car.mbs.SetPreStepUserFunction(pre_step)
    t0 = time.perf_counter()
    exu.SolveDynamic(car.mbs, car.settings)
    exchange(steps - 1, last=True)
    total = time.perf_counter() - t0
    cost = dict(step_s=total / steps, exchange_s=state["exchange"] / steps)
    return np.arange(steps + 1) * dt, forces, cost


def main():
    ap = client_arguments(__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="CSV: t_s, contact_force_w<j>_n")
    args = ap.parse_args()
    sc = scenario_of(railtrack, args, {"solver.integrator": "generalized-alpha",
                                       "solver.alpha_variant": "arnold-bruls"})
    track = railtrack.Client(args.instance) if args.instance else railtrack.Track(sc)
    with track:
        t, forces, cost = run(track, sc, args.speed)
        if args.shutdown and args.instance:
            track.shutdown()
    with open(args.out, "w") as f:
        f.write(",".join(["t_s"] + [f"contact_force_w{j}_n" for j in range(forces.shape[1])]) + "\n")
        for k in range(len(t)):
            f.write(",".join(repr(float(v)) for v in (t[k], *forces[k])) + "\n")
    print(f"{len(t) - 1} steps, {forces.shape[1]} wheels: max contact force "
          f"{forces.max() / 1e3:.1f} kN; {cost['step_s'] * 1e6:.0f} µs per step "
          f"({cost['exchange_s'] * 1e6:.0f} µs of it the exchange); wrote {args.out}")


if __name__ == "__main__":
    main()
