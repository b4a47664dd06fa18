"""railtrack: railway track dynamics from Python.

An Euler-Bernoulli (or Timoshenko) rail on discrete sleepers with pads and ballast, a vehicle,
a Hertz or linear wheel-rail contact and wheel flats or rail irregularities, integrated with
Wilson-theta, Newmark or HHT-alpha; the same solver as the `railtrack` command line.

    import railtrack
    runs = railtrack.run(overrides={"run.speeds_kmh": [300]})
    r = runs[0]
    r.history["contact_force_n"].max(), r.summary["max_contact_force_n"]

- `run(scenario=None, overrides=None, speeds=None)`: the in-process run, per speed, with the
  columns of `history.csv` as numpy arrays and the summary of `summary.json`.
- `Scenario`: load a TOML file or text over the embedded default, override keys, show it.
- `static(...)`, `receptance(...)`: as `railtrack static` and `railtrack receptance`.
- `sweep(study, client=None, out=None)`: a study file as `railtrack sweep` runs it, on local
  threads or on a `dask.distributed` cluster (`python -m railtrack.sweep`).
- `settle(settle_file, client=None, out=None)`: a settlement as `railtrack settle` runs it, each
  cycle's trains on local threads or on a Dask cluster (`python -m railtrack.settle`).
- `Track` (embedded) and `Client` (a running `railtrack serve`): the C ABI's calls for a
  vehicle written in Python, with the same semantics, so one line switches between them.

Units are SI; displacements are downward positive, contact forces compressive positive.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from . import sweep  # the module is callable: railtrack.sweep(study, client=None, out=None)
from . import settle  # callable too: railtrack.settle(settle_file, client=None, out=None)

__all__ = [
    "Scenario",
    "SpeedResult",
    "run",
    "sweep",
    "settle",
    "enter_realtime",
    "static",
    "receptance",
    "Track",
    "Client",
    "StepResult",
    "PROBE_COLUMNS",
    "LATERAL_PROBE_COLUMNS",
    "STRUCTURE_PROBE_COLUMNS",
    "RailtrackError",
    "COUPLING_DISPLACEMENT",
    "COUPLING_FORCE",
    "__version__",
]

__version__ = _native.version()

#: The track solves the contact law from wheel displacements.
COUPLING_DISPLACEMENT = 1
#: The caller sends contact forces.
COUPLING_FORCE = 2


class RailtrackError(RuntimeError):
    """A refusal of the track or the server (its status and message), or a transport error."""


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if not math.isfinite(f):
            return {math.inf: "inf", -math.inf: "-inf"}.get(f, "nan")
        return repr(f)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"override value {v!r}: expected a number, bool, string or list")


def _sets(overrides: Optional[Mapping[str, object]]) -> List[str]:
    if overrides is None:
        return []
    if not isinstance(overrides, Mapping):
        raise TypeError("overrides: expected a mapping of dotted keys to values, e.g. {'solver.dt_s': 2e-5}")
    return [f"{k}={_toml_value(v)}" for k, v in overrides.items()]


class Scenario:
    """A scenario: the embedded default, a user layer (TOML file or text) over it, and
    overrides. Immutable: `override` returns a new scenario. Invalid keys or values raise
    `ValueError` naming the key, the value and the allowed range."""

    def __init__(self, text: Optional[str] = None, name: str = "text", sets: Sequence[str] = ()):
        self._text = text
        self._name = name
        self._sets = list(sets)
        self._resolved = _native.resolve(text, name, self._sets)

    @classmethod
    def default(cls) -> "Scenario":
        """The embedded default (`paper2016`)."""
        return cls(None, "paper2016")

    @classmethod
    def load(cls, path: Union[str, os.PathLike], overrides: Optional[Mapping[str, object]] = None) -> "Scenario":
        """A TOML file over the embedded default, then `overrides`."""
        p = os.fspath(path)
        with open(p, encoding="utf-8") as f:
            text = f.read()
        return cls(text, p, _sets(overrides))

    @classmethod
    def from_toml(cls, text: str, overrides: Optional[Mapping[str, object]] = None) -> "Scenario":
        """TOML text over the embedded default, then `overrides`."""
        return cls(text, "text", _sets(overrides))

    def override(self, overrides: Optional[Mapping[str, object]] = None, **keys) -> "Scenario":
        """A copy with more overrides: a mapping of dotted keys (`{"solver.dt_s": 2e-5}`), or
        keyword arguments with `__` for the dots (`solver__dt_s=2e-5`)."""
        extra = _sets(overrides) + _sets({k.replace("__", "."): v for k, v in keys.items()})
        return Scenario(self._text, self._name, self._sets + extra)

    def show(self) -> str:
        """The fully resolved scenario as TOML (what `railtrack scenario show` prints)."""
        return self._resolved

    def to_dict(self) -> dict:
        """The resolved scenario as nested dictionaries (Python 3.11+: tomllib)."""
        import tomllib

        return tomllib.loads(self._resolved)

    def __repr__(self) -> str:
        return f"Scenario({self._name!r}, overrides={self._sets!r})"

    # The layers handed to the native functions.
    def _layers(self, overrides) -> Tuple[Optional[str], str, List[str]]:
        return self._text, self._name, self._sets + _sets(overrides)


def _scenario(scenario) -> Scenario:
    if scenario is None:
        return Scenario.default()
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, os.PathLike)):
        return Scenario.load(scenario)
    raise TypeError("scenario: expected None, a path or a railtrack.Scenario")


def _columns(names: Sequence[str], data: Sequence[bytes]) -> Dict[str, np.ndarray]:
    return {n: np.frombuffer(d, dtype="<f8") for n, d in zip(names, data)}


@dataclass
class SpeedResult:
    """One run: `history` maps the columns of `history.csv` to arrays (one value per step,
    t = 0 included), `summary` is that speed's entry of `summary.json`, `wheel_forces_n` the
    contact force of every wheel (steps × wheels, N)."""

    speed_kmh: float
    history: Dict[str, np.ndarray]
    summary: dict
    wheel_forces_n: np.ndarray = field(repr=False)

    def __getitem__(self, column: str) -> np.ndarray:
        return self.history[column]


def run(scenario=None, overrides: Optional[Mapping[str, object]] = None,
        speeds: Optional[Iterable[float]] = None) -> List[SpeedResult]:
    """The in-process run (`railtrack run`) for each speed of the scenario (or `speeds`, km/h).
    Each result's `history` has the columns of `history.csv` (on the 3-D track also
    `lateral_force_n`, `rail_lat_disp_contact_m`, `rail_roll_contact_rad`,
    `rail_lat_disp_probe_m` and `rail_lat_acc_probe_m_s2`)."""
    text, name, sets = _scenario(scenario)._layers(overrides)
    out = []
    for speed, cols, data, summary, n_wheels, forces in _native.run(
        text, name, sets, None if speeds is None else [float(v) for v in speeds]
    ):
        h = _columns(cols, data)
        f = np.frombuffer(forces, dtype="<f8")
        f = f.reshape(-1, n_wheels) if n_wheels > 0 and f.size else h["contact_force_n"].reshape(-1, 1)
        out.append(SpeedResult(speed, h, json.loads(summary), f))
    return out


def static(scenario=None, loads: Optional[Sequence[Sequence[float]]] = None,
           overrides: Optional[Mapping[str, object]] = None) -> Tuple[Dict[str, np.ndarray], Dict[str, np.ndarray]]:
    """Static deflection (`railtrack static`) under point loads (default: the vehicle's wheels
    with the leading one at `run.probe_x_m`). Each load is `(x_m, P_n)`, `(x_m, P_n, rail)`
    or, on the 3-D track (`track.model = "3d"`), `(x_m, P_n, rail, Y_n, e_m)`: a lateral force
    on the running surface and the contact point's offset from the rail's centre line, both
    towards rail 1 (as `--load X_M:P_N[:RAIL[:Y_N[:E_M]]]`). Returns the columns of
    `static_rail.csv` and `static_sleepers.csv` (on the 3-D track with `rail_<r>_lat_disp_m`,
    `rail_<r>_roll_rad` and `sleeper_lat_disp_m`)."""
    text, name, sets = _scenario(scenario)._layers(overrides)
    lv = None if loads is None else [[float(v) for v in load] for load in loads]
    rc, rd, sc, sd, _ = _native.static_deflection(text, name, sets, lv)
    return _columns(rc, rd), _columns(sc, sd)


def receptance(scenario=None, overrides: Optional[Mapping[str, object]] = None,
               direction: str = "vertical") -> Dict[str, np.ndarray]:
    """Point receptance (`railtrack receptance --direction`): the columns of `receptance.csv`.
    `direction` is "vertical" (default), or on the 3-D track "lateral" or "roll"."""
    text, name, sets = _scenario(scenario)._layers(overrides)
    cols, data = _native.receptance(text, name, sets, direction)
    return _columns(cols, data)


#: Columns of `StepResult.probes` (one row per probe: every probe on rail 0, then on rail 1).
PROBE_COLUMNS = ("x_m", "rail_disp_m", "rail_vel_m_s", "rail_acc_m_s2", "sleeper_disp_m",
                 "sleeper_vel_m_s", "sleeper_acc_m_s2", "rail")
LATERAL_PROBE_COLUMNS = ("lat_disp_m", "lat_vel_m_s", "lat_acc_m_s2", "roll_rad",
                         "roll_rate_rad_s", "roll_acc_rad_s2")
#: Columns of `StepResult.structure_probes` (a track with a bridge deck or a slab): what is
#: under the probe (0 the ground, 1 a deck, 2 a slab) and its motion, m, m/s, m/s².
STRUCTURE_PROBE_COLUMNS = ("kind", "disp_m", "vel_m_s", "acc_m_s2")


@dataclass
class StepResult:
    """Every answer of a start or a step (arrays of the wheel count; compliances N × N, m/N;
    `probes` one row per probe with the columns `PROBE_COLUMNS`). The contact quantities are at
    the collocation time t + θΔt, the rail state under each wheel (`rail_disp_m`,
    `rail_vel_m_s`, `rail_acc_m_s2`) and the probes at t + Δt. The `next_*` are there when
    the call prepared the next step (`next_x_m`), else None."""

    contact_force_n: np.ndarray
    rail_disp_m: np.ndarray
    w_free_m: np.ndarray
    compliance: np.ndarray
    next_w_free_m: Optional[np.ndarray] = None
    next_compliance: Optional[np.ndarray] = None
    penetration_m: Optional[np.ndarray] = None
    rail_disp_colloc_m: Optional[np.ndarray] = None
    rail_vel_m_s: Optional[np.ndarray] = None
    rail_acc_m_s2: Optional[np.ndarray] = None
    rail_irregularity_m: Optional[np.ndarray] = None
    next_rail_irregularity_m: Optional[np.ndarray] = None
    probes: Optional[np.ndarray] = None
    rail_irregularity_end_m: Optional[np.ndarray] = None
    # The 3-D track (track.model = "3d"): lateral displacements of the running surface v + hφ,
    # positive towards rail 1, roll positive turning the head towards rail 1; None on a
    # vertical track.
    rail_lat_disp_m: Optional[np.ndarray] = None
    rail_lat_vel_m_s: Optional[np.ndarray] = None
    rail_roll_rad: Optional[np.ndarray] = None
    rail_roll_rate_rad_s: Optional[np.ndarray] = None
    rail_lat_disp_colloc_m: Optional[np.ndarray] = None
    rail_roll_colloc_rad: Optional[np.ndarray] = None
    lat_free_m: Optional[np.ndarray] = None
    lat_vel_free_m_s: Optional[np.ndarray] = None
    compliance_qy: Optional[np.ndarray] = None
    compliance_yy: Optional[np.ndarray] = None
    next_lat_free_m: Optional[np.ndarray] = None
    next_lat_vel_free_m_s: Optional[np.ndarray] = None
    next_compliance_qy: Optional[np.ndarray] = None
    next_compliance_yy: Optional[np.ndarray] = None
    lateral_probes: Optional[np.ndarray] = None
    # A track with a bridge deck or a slab: one row per probe with the columns
    # `STRUCTURE_PROBE_COLUMNS` (kind 0 the ground, 1 a deck, 2 a slab; the structure's
    # displacement, velocity and acceleration there, downward positive); None otherwise.
    structure_probes: Optional[np.ndarray] = None


def _result(d: dict) -> StepResult:
    n = len(d["contact_force_n"])
    a = lambda k: np.asarray(d[k]) if k in d else None  # noqa: E731
    m = lambda k: np.asarray(d[k]).reshape(n, n) if k in d else None  # noqa: E731
    nc = d.get("next_compliance")
    lp = d.get("lateral_probes")
    sp = d.get("structure_probes")
    lateral = dict(
        (k, a(k)) for k in ("rail_lat_disp_m", "rail_lat_vel_m_s", "rail_roll_rad",
                            "rail_roll_rate_rad_s", "rail_lat_disp_colloc_m",
                            "rail_roll_colloc_rad", "lat_free_m", "lat_vel_free_m_s",
                            "next_lat_free_m", "next_lat_vel_free_m_s"))
    lateral.update((k, m(k)) for k in ("compliance_qy", "compliance_yy", "next_compliance_qy",
                                       "next_compliance_yy"))
    return StepResult(
        contact_force_n=a("contact_force_n"), rail_disp_m=a("rail_disp_m"),
        w_free_m=a("w_free_m"), compliance=np.asarray(d["compliance"]).reshape(n, n),
        next_w_free_m=a("next_w_free_m"),
        next_compliance=None if nc is None else np.asarray(nc).reshape(n, n),
        penetration_m=a("penetration_m"), rail_disp_colloc_m=a("rail_disp_colloc_m"),
        rail_vel_m_s=a("rail_vel_m_s"), rail_acc_m_s2=a("rail_acc_m_s2"),
        rail_irregularity_m=a("rail_irregularity_m"),
        next_rail_irregularity_m=a("next_rail_irregularity_m"),
        probes=np.asarray(d["probes"], dtype=float).reshape(-1, len(PROBE_COLUMNS)),
        rail_irregularity_end_m=a("rail_irregularity_end_m"),
        lateral_probes=None if lp is None else np.asarray(lp, dtype=float).reshape(
            -1, len(LATERAL_PROBE_COLUMNS)),
        structure_probes=None if sp is None else np.asarray(sp, dtype=float).reshape(
            -1, len(STRUCTURE_PROBE_COLUMNS)),
        **lateral)


class _FastStep:
    """The arrays of `step_fast`: inputs (x_m, x_end_m, input, irregularity_m, next_x_m) and the
    answer (11 per-wheel blocks, the two compliances, the probes), with the views of one
    `StepResult` into them."""

    FIELDS = 11

    def __init__(self, n: int, n_probes: int):
        self.n = n
        # Two bytearrays that the native step reads and writes, with numpy views of them.
        self.inp_buf = bytearray(8 * 5 * n)
        self.inp = np.frombuffer(self.inp_buf, dtype=np.float64)
        c0 = self.FIELDS * n
        self.out_len = c0 + 2 * n * n + len(PROBE_COLUMNS) * n_probes
        self.out_buf = bytearray(8 * self.out_len)
        o = self.out = np.frombuffer(self.out_buf, dtype=np.float64)
        v = lambda k: o[k * n:(k + 1) * n]  # noqa: E731
        self.result = StepResult(
            contact_force_n=v(0), penetration_m=v(1), rail_disp_colloc_m=v(2), rail_disp_m=v(3),
            rail_vel_m_s=v(4), rail_acc_m_s2=v(5), w_free_m=v(6), rail_irregularity_m=v(7),
            rail_irregularity_end_m=v(10), compliance=o[c0:c0 + n * n].reshape(n, n),
            probes=o[c0 + 2 * n * n:].reshape(n_probes, len(PROBE_COLUMNS)))
        self.next = (v(8), o[c0 + n * n:c0 + 2 * n * n].reshape(n, n), v(9))


def _wrap(f, *args, **kw):
    try:
        return f(*args, **kw)
    except RuntimeError as e:
        raise RailtrackError(str(e)) from None


class _Handle:
    """The calls of the C ABI (interfaces/railtrack.h) on one handle."""

    def __init__(self, native):
        self._h = native
        self._shape = None  # (wheels, probes) of the running session
        self._fast = None
        self._lateral_session = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def info(self) -> Tuple[float, float, float]:
        """`(dt_s, theta, track_length_m)` (NaN for a client before its handshake)."""
        return self._h.info()

    @property
    def dt_s(self) -> float:
        return self.info()[0]

    @property
    def theta(self) -> float:
        """Collocation fraction: the step's inputs refer to t + θΔt."""
        return self.info()[1]

    def start(self, x_m: Sequence[float], static_load_n: Sequence[float], *,
              coupling: int = COUPLING_DISPLACEMENT, dt_s: Optional[float] = None,
              wheel_radius_m: float = 0.46, rails: Optional[Sequence[int]] = None,
              next_x_m: Optional[Sequence[float]] = None,
              lateral_force_n: Optional[Sequence[float]] = None,
              contact_offset_m: Optional[Sequence[float]] = None) -> StepResult:
        """Starts a session: wheels at `x_m` carrying `static_load_n` in static equilibrium,
        wheel j on rail `rails[j]` (0 left, 1 right; default all on rail 0). With `next_x_m`
        (the collocation positions of step 0) the answer also holds the compliance of step 0
        (`next_*`). Returns every answer: the static loads as contact forces, the rail under
        each wheel, the rail irregularities, the probes.

        On a 3-D track (`track.model = "3d"`) `lateral_force_n` (N, on the running surface) and
        `contact_offset_m` (m, from the rail's centre line, |e| ≤ 0.05), both positive towards
        rail 1, are the static lateral loads; giving either makes the session lateral (a client
        opens a lateral session) and the answers carry the lateral fields of `StepResult`."""
        _wrap(self._h.set_rails, [int(r) for r in (rails or [])])
        self._set_lateral(lateral_force_n, contact_offset_m, len(np.atleast_1d(x_m)))
        if dt_s is None:
            dt_s = self.dt_s
            if math.isnan(dt_s):
                raise ValueError("dt_s: a client must give the server's Δt (railtrack scenario show)")
        f = lambda v: None if v is None else [float(x) for x in np.atleast_1d(v)]  # noqa: E731
        r = _result(_wrap(self._h.start, int(coupling), float(dt_s), f(x_m), f(static_load_n),
                          float(wheel_radius_m), f(next_x_m)))
        self._shape = (len(r.contact_force_n), r.probes.shape[0])
        self._fast = None
        self._lateral_session = r.compliance_yy is not None
        return r

    def handshake(self, x_m: Sequence[float], static_load_n: Sequence[float], *,
                  coupling: int = COUPLING_DISPLACEMENT, dt_s: Optional[float] = None,
                  wheel_radius_m: float = 0.46,
                  rails: Optional[Sequence[int]] = None) -> np.ndarray:
        """`start` without preparing step 0; returns the rail displacement under each wheel,
        m."""
        return self.start(x_m, static_load_n, coupling=coupling, dt_s=dt_s,
                          wheel_radius_m=wheel_radius_m, rails=rails).rail_disp_m

    def integrator(self) -> dict:
        """The track's integrator: `{"kind": "wilson-theta" | "newmark" | "hht" |
        "generalized-alpha", "code", "theta", "beta", "gamma", "alpha", "alpha_m", "alpha_f"}`,
        with `"variant": "chung-hulbert" | "arnold-bruls"` for generalized-alpha (codes 4, 5); a
        client: the server's, known after its first start."""
        return _wrap(self._h.integrator)

    def _set_lateral(self, y, e, n: int) -> None:
        """The lateral inputs of the next start or step (zeros for what is not given; nothing
        at all clears them)."""
        if y is None and e is None:
            _wrap(self._h.set_lateral, [], [])
            return
        y = [0.0] * n if y is None else [float(v) for v in np.atleast_1d(y)]
        e = [0.0] * n if e is None else [float(v) for v in np.atleast_1d(e)]
        _wrap(self._h.set_lateral, y, e)

    def step(self, x_m, x_end_m, input, irregularity_m=None, next_x_m=None,
             tentative: bool = False, lateral_force_n=None, contact_offset_m=None) -> StepResult:
        """One step from t = kΔt: wheels at the collocation positions `x_m` and at `x_end_m` at
        t + Δt; `input` is the wheel displacement (m, displacement coupling) or the contact force
        (N, force coupling) at the collocation time; `irregularity_m` the whole irregularity
        under each wheel (displacement coupling only); `next_x_m` asks for the next step's
        `w_free`, compliance and rail irregularity; `tentative` computes without committing.
        On a 3-D track `lateral_force_n` and `contact_offset_m` are the wheels' lateral forces
        and contact offsets at the collocation time (as in `start`; not given: 0)."""
        f = lambda v: None if v is None else [float(x) for x in np.atleast_1d(v)]  # noqa: E731
        if self._lateral_session or lateral_force_n is not None or contact_offset_m is not None:
            n = len(np.atleast_1d(x_m))
            y = [0.0] * n if lateral_force_n is None else lateral_force_n
            self._set_lateral(y, contact_offset_m, n)
        return _result(_wrap(self._h.step, f(x_m), f(x_end_m), f(input), f(irregularity_m),
                             f(next_x_m), bool(tentative)))

    def step_fast(self, x_m, x_end_m, input, irregularity_m=None, next_x_m=None,
                  tentative: bool = False) -> StepResult:
        """`step` without allocating: the inputs are copied into arrays of this handle and the
        answer is written into one `StepResult` of this handle, whose arrays are views that the
        next `step_fast` overwrites — copy what you keep (`r.contact_force_n.copy()`). The
        same numbers as `step`, bit for bit; for vehicles that step in lockstep in Python. It
        carries the vertical answers only; on a 3-D track the lateral forces and offsets are
        those of the last `start` or `step`."""
        f = self._fast
        if f is None:
            if self._shape is None:
                raise RailtrackError("step_fast: no session: start one first")
            f = self._fast = _FastStep(*self._shape)
        n, inp = f.n, f.inp
        inp[0:n] = x_m
        inp[n:2 * n] = x_end_m
        inp[2 * n:3 * n] = input
        if irregularity_m is not None:
            inp[3 * n:4 * n] = irregularity_m
        if next_x_m is not None:
            inp[4 * n:5 * n] = next_x_m
        try:
            prepared = self._h.step_raw(f.inp_buf, f.out_buf,
                                        irregularity_m is not None, next_x_m is not None,
                                        bool(tentative))
        except RuntimeError as e:
            raise RailtrackError(str(e)) from None
        r = f.result
        if prepared:
            r.next_w_free_m, r.next_compliance, r.next_rail_irregularity_m = f.next
        else:
            r.next_w_free_m = r.next_compliance = r.next_rail_irregularity_m = None
        return r

    def release(self) -> None:
        """Ends the session (a server keeps serving for another client)."""
        _wrap(self._h.release)

    def reset(self) -> None:
        """Back to the state of the handshake."""
        _wrap(self._h.reset)

    def ping(self) -> None:
        _wrap(self._h.ping)

    def close(self) -> None:
        self._h.close()


class Track(_Handle):
    """The track of a scenario, solved in this process (the C ABI's embedded handle)."""

    def __init__(self, scenario=None, overrides: Optional[Mapping[str, object]] = None):
        sc = _scenario(scenario)
        if overrides:
            sc = sc.override(overrides)
        super().__init__(_native.Handle.embedded(sc.show()))
        self.scenario = sc

    def checkpoint(self) -> bytes:
        """The complete state, in memory."""
        return _wrap(self._h.checkpoint)

    def restore(self, state: bytes) -> None:
        """Back to a state of `checkpoint` (refused, and nothing changes, for another track)."""
        _wrap(self._h.restore, state)


class Client(_Handle):
    """A client of `railtrack serve --instance <instance>` over iceoryx2."""

    def __init__(self, instance: str = "railtrack", timeout_s: float = 5.0, wait: str = "spin"):
        """`wait`: "spin" (the default: busy-polls up to 50 µs, adapting to the server, then
        blocks), "busy" (lowest latency, one core busy) or "block". Other Python threads run
        while it waits for the server."""
        codes = {"busy": 0, "spin": 1, "block": 2}
        if wait not in codes:
            raise ValueError(f"wait = {wait!r}: expected 'busy', 'spin' or 'block'")
        try:
            h = _native.Handle.client(instance, float(timeout_s), codes[wait])
        except RuntimeError as e:
            raise RailtrackError(str(e)) from None
        super().__init__(h)

    def shutdown(self) -> None:
        """Asks the server to stop."""
        _wrap(self._h.shutdown)


def enter_realtime(cpu: Optional[int] = None, priority: int = 80) -> Dict[str, object]:
    """Puts the calling thread (the one that steps a `Client`) into the real-time mode of
    `railtrack vehicle --realtime`: memory locked, stack prefaulted, pinned to `cpu` (default:
    the first core this process may use) and under SCHED_FIFO at `priority` (1-99). Returns what
    holds (`locked`, `pinned`, `fifo`) and `refused`: what the host refused and why. Raises
    `ValueError` for a core outside the process's set or a priority outside 1-99. Results never
    depend on it."""
    locked, pinned, fifo, refused = _native.enter_realtime(cpu, int(priority))
    return {"locked": locked, "pinned": pinned, "fifo": fifo, "refused": refused}
