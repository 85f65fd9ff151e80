"""Chrono SCM's node law (``kernels/physics/scm_node.py``) against its closed forms, and the time-stepped rig
(``terrasim.simulation.scm_rig``): a plate's pressure-sinkage path, Janosi shear under constant sliding, Chrono's
patch b of a rectangle, a resting wheel's vertical support, the balance of a rolling wheel, bad input."""

import dataclasses
import math

import numpy as np
import pytest

from terrasim.analytic.scm import ScmSoil
from terrasim.errors import InputError
from terrasim.kernels.backends.numpy_backend import OPS
from terrasim.kernels.physics import scm_node as S
from terrasim.scene import load_soil, load_vehicle
from terrasim.simulation.scm_rig import ScmRig, stable_time_step

LAW = S.make_scm_nodes(OPS)
SOIL = ScmSoil.from_muro(load_soil("front"), 5e8, 0.0)  # no damping: the quasi-static closed forms
CELL = 0.01


def _press(bottom, state, soil=SOIL, one_over_b=10.0, velocity_z=0.0, velocity_x=0.0, omega=0.0, dt=1e-3):
    """One node (a plate's: right under the rim's centre, whose lower surface is ``bottom``)."""
    radius = 1.0  # (the node under the centre: its lower surface is the plate)
    hit, rim = LAW.ray_hit(0.0, 0.0, state[0], 0.0, 0.0, bottom + radius, radius, 1.0, 0.1, 0.5)
    node = LAW.node_contact(0.0, CELL, 0.0, 0.0, 1.0, soil.Bekker_Kphi, soil.Bekker_Kc, soil.Bekker_n,
                            soil.Mohr_cohesion, math.tan(math.radians(soil.Mohr_friction)), soil.Janosi_shear,
                            soil.elastic_K, soil.damping_R, 0.0, bottom + radius, velocity_x, velocity_z, omega,
                            one_over_b, dt, hit, rim, *state)
    return node, (node[S.NODE_LEVEL], node[S.NODE_SINKAGE_PLASTIC], node[S.NODE_SIGMA_YIELD], node[S.NODE_SHEAR])


def test_a_plate_pressed_follows_bekker_and_unloads_along_K():
    """Pushed down at constant speed the node's pressure is (Kc / b + Kphi) z^n at every sinkage; pulled back it
    falls along K from the largest, K (z - z_p) with z_p = z_max - sigma_max / K, to nothing at z_p; pressed again it
    reloads along K and joins Bekker's curve at z_max."""
    state, b = (0.0, 0.0, 0.0, 0.0), 0.1
    modulus = SOIL.Bekker_Kc / b + SOIL.Bekker_Kphi
    for z in np.linspace(1e-4, 0.02, 40):
        node, state = _press(-z, state, one_over_b=1 / b)
        assert node[S.NODE_FORCE_Z] / CELL**2 == pytest.approx(modulus * z**SOIL.Bekker_n, rel=1e-8)
    top = modulus * 0.02**SOIL.Bekker_n
    plastic = 0.02 - top / SOIL.elastic_K
    assert state[1] == pytest.approx(plastic, rel=1e-8)
    for z in np.linspace(0.02, plastic + 1e-7, 10):
        node, state = _press(-z, state, one_over_b=1 / b)
        assert node[S.NODE_FORCE_Z] / CELL**2 == pytest.approx(SOIL.elastic_K * (z - plastic), rel=1e-9, abs=1e-6)
    node, state = _press(-(plastic - 1e-4), state, one_over_b=1 / b)
    assert node[S.NODE_FORCE_Z] == 0.0 and node[S.NODE_IN_CONTACT] == 0.0  # unilateral: lifted off
    node, state = _press(-0.021, state, one_over_b=1 / b)  # past z_max: Bekker again
    assert node[S.NODE_FORCE_Z] / CELL**2 == pytest.approx(modulus * 0.021**SOIL.Bekker_n, rel=1e-8)


def test_damping_adds_R_times_the_speed_into_the_soil():
    soil = ScmSoil.from_muro(load_soil("front"), 5e8, 3e4)
    still, _ = _press(-0.01, (0.0, 0.0, 0.0, 0.0), soil=soil)
    moving, _ = _press(-0.01, (0.0, 0.0, 0.0, 0.0), soil=soil, velocity_z=-0.05)
    assert (moving[S.NODE_FORCE_Z] - still[S.NODE_FORCE_Z]) / CELL**2 == pytest.approx(3e4 * 0.05, rel=1e-9)


@pytest.mark.parametrize("speed", [0.02, -0.05])
def test_a_node_sliding_at_constant_speed_builds_janosi_shear(speed):
    """Held at one sinkage while the rim slides over it at v: k = |v| t, tau = (c + sigma tan phi)(1 - exp(-k/J)),
    the force against the sliding; the shear is forgotten once the node leaves contact."""
    state = (0.0, 0.0, 0.0, 0.0)
    mu, dt = math.tan(math.radians(SOIL.Mohr_friction)), 1e-3
    for k in range(1, 201):
        node, state = _press(-0.01, state, velocity_x=speed, dt=dt)
        sigma = node[S.NODE_FORCE_Z] / CELL**2
        slid = abs(speed) * k * dt
        tau = (SOIL.Mohr_cohesion + sigma * mu) * (1.0 - math.exp(-slid / SOIL.Janosi_shear))
        assert state[3] == pytest.approx(slid, rel=1e-9)
        assert node[S.NODE_FORCE_X] == pytest.approx(-math.copysign(tau * CELL**2, speed), rel=1e-9)
    node, state = _press(0.05, state)  # the rim 5 cm above: no contact
    assert state[3] == 0.0


def test_patch_b_of_a_rectangle_is_chronos_hull_rule():
    """Chrono's b of a contact patch: 2 A / P of the convex hull of the nodes its rays hit; for a rectangle of
    nodes spanning l x w that is l w / (l + w)."""
    from terrasim.simulation.scm_rig import host_one_over_b

    law, wheel = S.make_scm_nodes(OPS), load_vehicle().front_wheel
    xs, ys = np.meshgrid(np.arange(31) * CELL, np.arange(11) * CELL)
    hit = np.ones((1, *xs.shape))
    length, width = 30 * CELL, 10 * CELL
    patch = lambda hits: host_one_over_b(law, hits, xs[None], ys[None], wheel.width, fixed=False)[0]  # noqa: E731
    assert 1.0 / patch(hit) == pytest.approx(length * width / (length + width))
    assert patch(np.zeros_like(hit)) == 0.0  # no patch: no Kc term (Chrono)


def test_a_resting_wheel_is_carried_vertically_by_the_soil():
    """A wheel set on flat soil, no forward or angular speed: it sinks until the nodes carry its load, the soil's
    force on it vertical (no horizontal force, no moment about its axle). (R 5e6 Pa s/m, about a third of critical
    here, so that it settles within the second: at SCM's 3e4 it bounces on K for long.)"""
    wheel = load_vehicle().front_wheel
    soil = ScmSoil.from_muro(load_soil("front"), 5e8, 5e6)
    result = ScmRig(soil, wheel, 1470.0, (0.0,), 0.005, speed=0.0).run(duration=1.0)
    steady = result.steady.iloc[0]
    assert steady.vertical_force_N == pytest.approx(1470.0, rel=1e-3)
    assert abs(steady.drawbar_pull_N) < 1e-9 and abs(steady.torque_Nm) < 1e-9
    assert 0.005 < steady.sinkage_m < 0.05


def test_a_rolling_wheel_is_in_vertical_balance_and_pulls_more_with_slip():
    """Rolling at constant V: the soil carries the load (vertical balance of the integrated body), a towed-like
    zero-slip wheel is resisted, and drawbar pull and torque grow with slip."""
    wheel = load_vehicle().front_wheel
    soil = ScmSoil.from_muro(load_soil("front"), 5e8, 3e4)
    steady = ScmRig(soil, wheel, 1470.0, (0.0, 0.1, 0.3), 0.01).run(duration=3.0).steady
    assert np.allclose(steady.vertical_force_N, 1470.0, rtol=2e-3)
    pull, torque = steady.drawbar_pull_N.to_numpy(), steady.torque_Nm.to_numpy()
    assert pull[0] < 0.0 < pull[1] < pull[2] and torque[0] < torque[1] < torque[2]


def test_a_time_step_past_the_stable_bound_is_refused_naming_it():
    wheel = load_vehicle().front_wheel
    bound = stable_time_step(1470.0 / 9.81, 5e8, wheel.radius, wheel.width)
    with pytest.raises(InputError, match="time_step"):
        ScmRig(SOIL, wheel, 1470.0, (0.1,), CELL, time_step=1.5 * bound)
    with pytest.raises(InputError, match="bekker_b"):
        ScmRig(SOIL, wheel, 1470.0, (0.1,), CELL, bekker_b="hull")
    with pytest.raises(InputError, match="slip"):
        ScmRig(SOIL, wheel, 1470.0, (1.0,), CELL)
    with pytest.raises(InputError, match="elastic_K"):
        ScmSoil("s", 2e6, 0.0, 1.1, 0.0, 30.0, 0.01, 1e6)
    with pytest.raises(InputError, match="Mohr_friction"):
        ScmSoil("s", 2e6, 0.0, 1.1, 0.0, 95.0, 0.01, 2e8)


@pytest.mark.parametrize("mode", ["patch", "fixed"])
def test_the_device_rig_gives_the_hosts_numbers(backend, mode):
    """The rig's five launches a step on Warp and Taichi (float32) give the NumPy host rig's (float64) steady
    sinkage, pull, torque and b: within float32's reach on a load of 1470 N (5e-4 of the load on the forces)."""
    if backend.name == "numpy":
        pytest.skip("the host rig is NumPy's")
    wheel, soil = load_vehicle().front_wheel, ScmSoil.from_muro(load_soil("front"), 5e8, 3e4)
    host = ScmRig(soil, wheel, 1470.0, (0.0, 0.2), 0.01, bekker_b=mode).run(duration=0.5).steady
    device = ScmRig(soil, wheel, 1470.0, (0.0, 0.2), 0.01, bekker_b=mode, backend=backend).run(duration=0.5).steady
    assert np.allclose(device.sinkage_m, host.sinkage_m, rtol=1e-4)
    assert np.allclose(device.bekker_b_m, host.bekker_b_m, rtol=1e-6)
    for column in ("drawbar_pull_N", "vertical_force_N"):
        assert np.allclose(device[column], host[column], atol=5e-4 * 1470.0), column
    assert np.allclose(device.torque_Nm, host.torque_Nm, atol=5e-4 * 1470.0 * wheel.radius)


def test_the_device_rig_replayed_from_a_captured_graph_is_the_rig_launched(backend, monkeypatch):
    """Warp's rig as blocks of steps captured once and replayed (the step count on the device, so a replay writes
    the next rows): the same time series as each step launched, exactly on the CPU's capture, within float32 on a
    GPU; every row written, none twice."""
    from .conftest import with_schedule

    if backend.name != "warp":
        pytest.skip("only Warp captures graphs")
    cpu = not backend.device.startswith("cuda")
    cache = {"launch_cache": 0} if cpu else {}
    wheel, soil = load_vehicle().front_wheel, ScmSoil.from_muro(load_soil("front"), 5e8, 3e4)
    backends = [with_schedule(backend, capture_graphs=graphs, **cache) for graphs in (False, True)]
    replays = []
    monkeypatch.setattr(backends[1], "replay", lambda graph, replay=backends[1].replay: (replays.append(graph),
                                                                                       replay(graph)))
    runs = [ScmRig(soil, wheel, 1470.0, (0.0, 0.2), 0.01, backend=rigs).run(duration=0.3).timeseries
            for rigs in backends]
    plain, captured = (run.to_numpy(dtype=float) for run in runs)
    assert len(replays) == 99  # 100 blocks of 3 steps: the first launched, then its graph
    assert len(captured) == 2 * 300 and np.all(np.diff(runs[1].time_s.to_numpy()[::2]) > 0)
    np.testing.assert_allclose(captured, plain, rtol=0.0 if cpu else 1e-5, atol=0.0 if cpu else 1e-3)


@pytest.mark.parametrize("degrees", [10.0, -15.0])
def test_a_resting_wheel_on_a_sloped_bin_is_carried_along_the_slopes_normal(degrees):
    """As Chrono's nodes take the initial terrain's normal: on a bin of slope beta a frictionless soil carries a
    resting wheel (no forward or angular speed) by normal pressure alone, so the soil's force lies along the
    plane's normal, F_x / F_z = -tan(beta), while the free vertical body carries its load; on the front soil the
    settling wheel's slide down the plane is resisted by shear, which turns the force up the slope: between the
    normal and the vertical. Its sinkage along the normal is the level bin's within 10 % (the load's normal share
    W cos(beta) and the shear's share move it a little)."""
    wheel = load_vehicle().front_wheel
    front = ScmSoil.from_muro(load_soil("front"), 5e8, 5e6)
    slippery = dataclasses.replace(front, Mohr_friction=1e-6, Mohr_cohesion=0.0)
    beta = math.radians(degrees)

    def resting(soil, slope=0.0):
        return ScmRig(soil, wheel, 1470.0, (0.0,), 0.005, speed=0.0, slope=slope).run(duration=1.0).steady.iloc[0]

    smooth, rough, level = resting(slippery, beta), resting(front, beta), resting(front)
    for steady in (smooth, rough):
        assert steady.vertical_force_N == pytest.approx(1470.0, rel=1e-3)
    assert smooth.drawbar_pull_N / smooth.vertical_force_N == pytest.approx(-math.tan(beta), rel=1e-3)
    turned = rough.drawbar_pull_N / rough.vertical_force_N / -math.tan(beta)
    assert 0.0 < turned < 0.9  # the same sign as the normal's, less of it
    assert rough.sinkage_m == pytest.approx(level.sinkage_m, rel=0.1)


def test_the_device_rig_on_a_sloped_bin_gives_the_hosts_numbers(backend):
    """A driven wheel (slip 0.2) climbing a 10 degree bin: the device rig (the bin's level and normal in its tables)
    gives the host's steady sinkage, pull and vertical force within float32's reach (5e-4 of the load)."""
    if backend.name == "numpy":
        pytest.skip("the host rig is NumPy's")
    wheel, soil = load_vehicle().front_wheel, ScmSoil.from_muro(load_soil("front"), 5e8, 3e4)
    rigs = [ScmRig(soil, wheel, 1470.0, (0.2,), 0.01, bekker_b="fixed", slope=math.radians(10.0), backend=device)
            for device in (None, backend)]
    host, device = (rig.run(duration=0.4).steady for rig in rigs)
    assert np.allclose(device.sinkage_m, host.sinkage_m, rtol=1e-3)
    for column in ("drawbar_pull_N", "vertical_force_N"):
        assert np.allclose(device[column], host[column], atol=5e-4 * 1470.0), column
