"""The time-stepped single-wheel rig under Chrono SCM's force model (``kernels/physics/scm_node.py``), the experiment
Chrono's tyre test rig runs: the wheel moves at a constant forward speed V with the angular speed its slip sets
(i = 1 - V / (R omega) driving, eq 3; skid i = R omega / V - 1 braking, eq 4), free vertically under its load (a
body of mass W / g), on a flat grid of SCM nodes.
Each time step is one force evaluation over the nodes and one semi-implicit Euler step of the vertical motion.
Several rigs (worlds: one slip each) step together: vectorised over their nodes in NumPy on the host, or, given a
Warp or Taichi backend, as five device launches a step (``kernels/scm_shells.py``) with no host round trip.

    rig = ScmRig(soil, wheel, load=1470.0, slips=(0.0, 0.1, 0.2, 0.3), cell_size=0.005)
    result = rig.run(duration=6.0)      # result.timeseries, result.steady
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pandas as pd

from terrasim.analytic.scm import ScmSoil, check_bekker_width
from terrasim.errors import InputError, check_range
from terrasim.kernels.backends.numpy_backend import OPS
from terrasim.kernels.physics import scm_node as S
from terrasim.kernels.physics import scm_rig_step as R
from terrasim.kernels.physics.scm_rig_step import ROW_FIELDS

GRAVITY = 9.81  # [m/s^2]
DEFAULT_TIME_STEP = 1e-3  # [s], Chrono's SCM demos' step
STEADY_SHARE = 0.5  # the steady values: means over the last half of the run's time
COLUMNS = [ROW_FIELDS[0], "slip", *ROW_FIELDS[1:]]  # the time series: a device row with its world's slip


@dataclasses.dataclass(frozen=True)
class ScmRigResult:
    timeseries: pd.DataFrame  # one row per world and step: time_s, slip, x_m, sinkage_m, drawbar_pull_N, ...
    steady: pd.DataFrame  # one row per slip: the means over the last half of the run
    steps: int
    seconds_per_step: float  # wall time of one time step of all the worlds [s]


def stable_time_step(mass: float, elastic_K: float, radius: float, width: float) -> float:
    """The largest time step the vertical integration stays stable at: 2 / omega_n of the wheel's mass on the
    stiffest spring the soil can be, K over the whole rim's footprint 2 R x B (symplectic Euler) [s]."""
    return 2.0 * math.sqrt(mass / (elastic_K * 2.0 * radius * width))


# a node's remembered values: the state's name, its place in ``scm_node.node_contact``'s vector
NODE_STATE = (("sinkage_plastic", S.NODE_SINKAGE_PLASTIC), ("sigma_yield", S.NODE_SIGMA_YIELD),
              ("shear_displacement", S.NODE_SHEAR), ("level", S.NODE_LEVEL))


def soil_values(soil: ScmSoil) -> dict:
    """SCM's soil constants under the rig table's names (``RIG_FIELDS``), in ``node_contact``'s order; mu the
    tangent of Mohr's friction angle."""
    return dict(Kphi=soil.Bekker_Kphi, Kc=soil.Bekker_Kc, n=soil.Bekker_n, cohesion=soil.Mohr_cohesion,
                mu=math.tan(math.radians(soil.Mohr_friction)), janosi=soil.Janosi_shear, elastic_K=soil.elastic_K,
                damping_R=soil.damping_R)


def host_nodes(law, soil: dict, x, cell: float, level_initial, normal_x, normal_z, centre_x, centre_z, velocity_x,
               velocity_z, omega, one_over_b, dt: float, hit, bottom, state: dict, window) -> tuple:
    """``node_contact`` over the host's window of nodes (``state``'s arrays at ``window``; ``soil`` is
    ``soil_values``'): the law's vector, the state left as it was (``store_nodes`` keeps it)."""
    return law.node_contact(x, cell, level_initial, normal_x, normal_z, *soil.values(), centre_x, centre_z,
                            velocity_x, velocity_z, omega, one_over_b, dt, hit, bottom, state["level"][window],
                            state["sinkage_plastic"][window], state["sigma_yield"][window],
                            state["shear_displacement"][window])


def store_nodes(state: dict, window, node) -> None:
    """The nodes' new remembered values (``host_nodes``' vector) into ``state`` at ``window``."""
    for name, field in NODE_STATE:
        state[name][window] = node[field]


def host_one_over_b(law, hit: np.ndarray, x: np.ndarray, y: np.ndarray, width: float, fixed: bool) -> np.ndarray:
    """1 / b per world: the wheel width's (``fixed``), or Chrono's patch rule (``scm_node.patch_one_over_b``) over
    the nodes hit."""
    if fixed:
        return np.full(hit.shape[0], 1.0 / width)
    hits = hit > 0.5
    low = lambda a: np.where(hits, a, np.inf).min(axis=(1, 2))  # noqa: E731
    high = lambda a: np.where(hits, a, -np.inf).max(axis=(1, 2))  # noqa: E731
    return law.patch_one_over_b(low(x), high(x), low(y), high(y))


class ScmRig:
    """Wheels of one size on SCM soil, one world per slip, stepping together.

    Args:
        soil: an ``ScmSoil`` (SCM's parameters under Chrono's names).
        wheel: the wheel (``radius``, ``width`` [m]).
        load: the vertical load W [N] (the body's mass is W / g).
        slips: one world per slip in (-1, 1): driving i = 1 - V / (R omega) (eq 3), braking (skid < 0)
            i = R omega / V - 1 (eq 4).
        cell_size: the node spacing [m].
        speed: the forward speed V [m/s].
        time_step: dt [s]; below ``stable_time_step``.
        bekker_b: ``"patch"`` (Chrono: b = 2 A / P of the convex hull of the nodes its rays hit) or ``"fixed"`` (the
            wheel width).
        test_height: Chrono's ray test heights (up, down) [m].
        slope: the bin's slope along the travel [rad], within 45 degrees (> 0: the wheel drives uphill): its
            initial surface rises by tan(slope) a metre, each node's normal is the plane's (as Chrono's nodes take
            the initial terrain's normal), the wheel still moves at V along x and free vertically under its load;
            0: a level bin, every normal vertical.
        backend: a Warp or Taichi backend to step on its device (float32); None: NumPy on the host (float64).
    """

    def __init__(self, soil: ScmSoil, wheel, load: float, slips, cell_size: float, *, speed: float = 0.0707,
                 time_step: float = DEFAULT_TIME_STEP, bekker_b: str = "patch",
                 test_height=(S.TEST_HEIGHT_UP, S.TEST_HEIGHT_DOWN), backend=None, slope: float = 0.0):
        self.soil, self.radius, self.width = soil, float(wheel.radius), float(wheel.width)
        self.load, self.speed, self.dt = float(load), float(speed), float(time_step)
        self.slips = np.atleast_1d(np.asarray(slips, dtype=float))
        self.cell_size, self.bekker_b = float(cell_size), check_bekker_width(bekker_b, "bekker_b")
        self.test_up, self.test_down = (float(h) for h in test_height)
        self.slope = float(slope)
        self._check()
        self.mass = self.load / GRAVITY
        driving = self.slips >= 0.0
        self.omega = np.where(driving, self.speed / (self.radius * (1.0 - np.where(driving, self.slips, 0.0))),
                              self.speed * (1.0 + self.slips) / self.radius)  # eqs 3, 4
        self.law = S.make_scm_nodes(OPS)
        if backend is not None and backend.name not in ("warp", "taichi"):
            raise InputError("backend", backend.name, "warp or taichi (SCM's rig on a device), or none for NumPy on "
                                                      "the host")
        self.backend = backend

    def _check(self) -> None:
        check_range("load", self.load, low=0.0, low_open=True)
        check_range("speed", self.speed, low=0.0)  # 0: a wheel resting on the soil
        check_range("slope", self.slope, low=-math.radians(45.0), high=math.radians(45.0))
        check_range("cell_size", self.cell_size, low=1e-4, high=0.1 * self.radius)
        for slip in self.slips:
            check_range("slip", slip, low=-1.0, high=1.0, low_open=True, high_open=True)
        check_range("time_step", self.dt, low=0.0, low_open=True,
                    high=stable_time_step(self.load / GRAVITY, self.soil.elastic_K, self.radius, self.width),
                    high_open=True)

    def run(self, duration: float = 6.0, progress=None) -> ScmRigResult:
        """``duration`` seconds of travel [s]: the time series and the steady means."""
        check_range("duration", duration, low=0.0, low_open=True)
        worlds, cell, radius = len(self.slips), self.cell_size, self.radius
        length = self.speed * duration + 4.0 * radius
        xs = np.arange(0.0, length + cell, cell)
        half = 0.5 * self.width + 2.0 * cell
        ys = np.arange(-np.floor(half / cell), np.floor(half / cell) + 1) * cell
        shape = (worlds, len(ys), len(xs))
        if self.backend is not None:
            return self._run_on_device(duration, ys, shape, progress)
        x, y = np.broadcast_to(xs, shape), np.broadcast_to(ys[:, None], shape)
        rise, normal_x, normal_z = self._bin()
        level0 = x * rise  # the bin's initial surface, its normal n uniform
        state = dict(level=level0.copy(), sinkage_plastic=np.zeros(shape), sigma_yield=np.zeros(shape),
                     shear_displacement=np.zeros(shape))
        centre_x = np.full(worlds, 1.5 * radius)
        centre_z = np.full(worlds, radius + 1.5 * radius * rise)  # resting on the surface
        velocity_z = np.zeros(worlds)
        steps = int(round(duration / self.dt))
        reach = int(np.ceil(radius / cell)) + 2
        rows, started = [], time.perf_counter()
        soil = soil_values(self.soil)
        wx = lambda a: a[:, None, None]  # noqa: E731  a world's value over its nodes
        for step in range(steps):
            i0 = max(int(centre_x.min() / cell) - reach, 0)
            i1 = min(int(centre_x.max() / cell) + reach + 1, len(xs))
            window = (slice(None), slice(None), slice(i0, i1))
            hit, bottom = self.law.ray_hit(x[window], y[window], state["level"][window], wx(centre_x), 0.0,
                                           wx(centre_z), radius, self.width, self.test_up, self.test_down)
            one_over_b = host_one_over_b(self.law, hit, x[window], y[window], self.width, self.bekker_b == "fixed")
            node = host_nodes(self.law, soil, x[window], cell, level0[window], normal_x, normal_z, wx(centre_x),
                              wx(centre_z), self.speed, wx(velocity_z), wx(self.omega), wx(one_over_b), self.dt, hit,
                              bottom, state, window)
            store_nodes(state, window, node)
            force_x, force_z, moment_y = (node[f].sum(axis=(1, 2)) for f in (S.NODE_FORCE_X, S.NODE_FORCE_Z,
                                                                             S.NODE_MOMENT_Y))
            velocity_z = velocity_z + self.dt * (force_z - self.load) / self.mass  # semi-implicit Euler
            centre_z = centre_z + self.dt * velocity_z
            centre_x = centre_x + self.dt * self.speed
            rows.append(np.stack([np.full(worlds, (step + 1) * self.dt), self.slips, centre_x,
                                  radius - (centre_z - centre_x * rise) * normal_z,  # along the bin's normal
                                  force_x, force_z, -moment_y, 1.0 / np.maximum(one_over_b, 1e-12)], axis=1))
            if progress is not None:
                progress(step + 1, steps)
        seconds = (time.perf_counter() - started) / max(steps, 1)
        return self._result(pd.DataFrame(np.concatenate(rows), columns=COLUMNS), duration, steps, seconds)

    def _run_on_device(self, duration: float, ys: np.ndarray, shape, progress) -> ScmRigResult:
        from terrasim.kernels import scm_shells as D

        soil, steps = self.soil, int(round(duration / self.dt))
        values = dict(soil_values(soil), radius=self.radius, width=self.width, speed=self.speed, load=self.load,
                      mass=self.mass, dt=self.dt, test_up=self.test_up, test_down=self.test_down,
                      fixed_b=float(self.bekker_b == "fixed"), cell_size=self.cell_size)
        values["slope_tan"], values["normal_x"], values["normal_z"] = self._bin()
        values["x0"] = 0.0  # the bin's nodes from x = 0
        wheel = np.zeros((shape[0], D.WHEEL_COUNT))
        wheel[:, D.WHEEL_X], wheel[:, D.WHEEL_OMEGA] = 1.5 * self.radius, self.omega
        wheel[:, R.WHEEL_VX], wheel[:, R.WHEEL_RADIUS], wheel[:, R.WHEEL_WIDTH] = self.speed, self.radius, self.width
        wheel[:, D.WHEEL_Z] = self.radius + 1.5 * self.radius * values["slope_tan"]
        window = R.window_columns(self.radius, self.cell_size)
        started = time.perf_counter()
        xs = np.arange(shape[2]) * self.cell_size
        rows = D.run_device_rig(self.backend, np.array([values[name] for name in D.RIG_FIELDS]), ys, shape, window,
                                wheel, steps, progress, level=np.broadcast_to(xs * values["slope_tan"], shape).copy())
        seconds = (time.perf_counter() - started) / max(steps, 1)
        table = pd.DataFrame(rows.reshape(-1, rows.shape[-1]).astype(float), columns=list(D.ROW_FIELDS))
        table.insert(1, "slip", np.tile(self.slips, steps))
        return self._result(table, duration, steps, seconds)

    def _bin(self) -> tuple[float, float, float]:
        """The bin's initial surface: its rise along x per metre, and its normal (n_x, n_z) in the x-z plane."""
        return math.tan(self.slope), -math.sin(self.slope), math.cos(self.slope)

    def _result(self, table: pd.DataFrame, duration: float, steps: int, seconds: float) -> ScmRigResult:
        steady = table[table.time_s > (1.0 - STEADY_SHARE) * duration].groupby("slip", as_index=False).mean()
        return ScmRigResult(table, steady.drop(columns=["time_s", "x_m"]), steps, seconds)


__all__ = ["ScmRig", "ScmRigResult", "stable_time_step", "DEFAULT_TIME_STEP", "soil_values", "host_nodes",
           "store_nodes", "host_one_over_b"]
