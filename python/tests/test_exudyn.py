"""A car built in Exudyn (examples/exudyn) against railtrack's own run of the built-in car of
the same parameters, embedded and through `railtrack serve`.

Needs `exudyn` (PyPI `exudyn==1.13.6`, CPython 3.11); without it the tests are skipped with a
message, unless RAILTRACK_REQUIRE_EXUDYN is set (`.ci/run`).
"""

import os
import sys
from pathlib import Path

import numpy as np
import pytest

import railtrack

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples" / "exudyn"))
from served import cli, served  # noqa: E402

try:
    import exudyn  # noqa: F401
    HAVE_EXUDYN = True
except ImportError:
    HAVE_EXUDYN = False


@pytest.fixture(autouse=True)
def _needs_exudyn():
    if not HAVE_EXUDYN:
        if os.environ.get("RAILTRACK_REQUIRE_EXUDYN"):
            pytest.fail("RAILTRACK_REQUIRE_EXUDYN is set, but exudyn cannot be imported")
        pytest.skip("exudyn is not installed (pip install exudyn==1.13.6, CPython 3.11)")


# Short runs of the seed's flat impact (the flat meets the rail at 0.5 m after the start at
# 300 km/h), with Exudyn's default spectral radius.
BASE = {"run.speeds_kmh": [300], "run.start_x_m": 30.0, "solver.duration_s": 0.04,
        "solver.integrator": "generalized-alpha", "solver.alpha_variant": "arnold-bruls",
        "solver.rho_infinity": 0.9,
        "irregularity.wheel_flat.impact_x_m": 31.0}
FULL = {**BASE, "vehicle.kind": "full-car", "track.rails": 2}


def profile(tmp_path, amplitude_m):
    """Scenario keys of independent smooth profiles of the two rails (sampled every 2 cm): the
    wheelsets, bogies and car body roll."""
    x = np.arange(0.0, 300.0, 0.02)
    r0 = amplitude_m * (np.sin(2 * np.pi * x / 23.0) + 0.5 * np.sin(2 * np.pi * x / 9.1 + 1.0))
    r1 = amplitude_m * (np.sin(2 * np.pi * x / 17.0 + 2.0) + 0.5 * np.sin(2 * np.pi * x / 11.3 + 0.3))
    path = tmp_path / f"profile_{amplitude_m:g}.csv"
    np.savetxt(path, np.column_stack([x, r0, r1]), delimiter=",", header="x_m,rail_0_m,rail_1_m",
               comments="", fmt="%.17g")
    return {"irregularity.track.profile_csv": str(path), "irregularity.track.rails": "independent"}


def in_process(sc):
    return np.asarray(railtrack.run(sc)[0].wheel_forces_n)


def error(forces, ref):
    """Largest deviation of any wheel at any step, relative to the peak force."""
    assert forces.shape == ref.shape
    return np.max(np.abs(forces - ref)) / np.max(np.abs(ref))


def test_exudyn_half_car_on_one_rail_equals_the_built_in_car():
    import vehicle_exudyn

    sc = railtrack.Scenario.default().override({**BASE, "vehicle.kind": "half-car"})
    with railtrack.Track(sc) as track:
        assert track.integrator()["variant"] == "arnold-bruls"
        _, forces, cost = vehicle_exudyn.run(track, sc)
    ref = in_process(sc)
    err = error(forces, ref)
    print(f"Exudyn half car, embedded: max |ΔQ| = {err:.2e} of the peak, "
          f"{cost['step_s'] * 1e6:.0f} µs per step")
    assert ref.max() > 1.5 * ref[0].max(), "the flat's impact is in the run"
    assert err <= 1e-9


def test_exudyn_full_car_rolling_on_two_rails_equals_the_built_in_car_embedded_and_served(tmp_path):
    import vehicle_exudyn

    sc = railtrack.Scenario.default().override(
        {**FULL, **profile(tmp_path, 2e-4)})
    ref = in_process(sc)
    # The rails differ: the two wheels of a wheelset carry loads more than 1 % of the static
    # load apart (roll).
    assert np.max(np.abs(ref[:, 2] - ref[:, 3])) > 0.01 * ref[0].mean()
    with railtrack.Track(sc) as track:
        _, embedded, cost = vehicle_exudyn.run(track, sc)
    err = error(embedded, ref)
    print(f"Exudyn full car, embedded: max |ΔQ| = {err:.2e} of the peak, "
          f"{cost['step_s'] * 1e6:.0f} µs per step")
    assert err <= 1e-9

    with served(cli(), sc, tmp_path, "pytest-exudyn") as client:
        _, forces, cost = vehicle_exudyn.run(client, sc)
    err = error(forces, ref)
    print(f"Exudyn full car, served: max |ΔQ| = {err:.2e} of the peak, "
          f"{cost['step_s'] * 1e6:.0f} µs per step ({cost['exchange_s'] * 1e6:.0f} µs exchange)")
    assert err <= 1e-9


def test_on_rough_rails_the_difference_is_the_rigid_bodies_second_order_rotation():
    """Rails millimetres apart roll and pitch the bodies by ~1e-3 rad: Exudyn's rigid bodies
    rotate finitely, the built-in car is linear. Their equations differ first in terms of third
    order in the angles (sin a ≈ a − a³/6, the mass matrix's cos² a times an acceleration; the
    second-order terms act on the held yaw), so the force difference grows eight times when the
    rails' amplitude doubles. An error of the coupling would be linear in the amplitude and
    grow twice."""
    import vehicle_exudyn
    import tempfile

    errs = []
    with tempfile.TemporaryDirectory() as d:
        for a in (2e-3, 4e-3):
            sc = railtrack.Scenario.default().override(
                {**FULL, **profile(Path(d), a)})
            with railtrack.Track(sc) as track:
                _, forces, _ = vehicle_exudyn.run(track, sc)
            errs.append(error(forces, in_process(sc)))
    ratio = errs[1] / errs[0]
    print(f"rough rails: max |ΔQ| = {errs[0]:.2e}, {errs[1]:.2e} of the peak (ratio {ratio:.2f})")
    assert 7.2 <= ratio <= 8.8
