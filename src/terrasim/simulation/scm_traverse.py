"""The two-axle vehicle on Chrono SCM's nodes, time-stepped: ``terrasim run`` with ``run.model = "scm"``.

The scene's vehicle (one wheel track, the mass of its half) drives along its terrain at a constant speed, free in
heave and pitch, each wheel's contact SCM's own (``kernels/physics/scm_node.py``: vertical rays, elastic trial,
Bekker yield, damping, Janosi shear against the sliding), the body's step ``kernels/physics/scm_vehicle.py``. Both
wheels run on one node grid: the rear meets the soil the front has sunk and sheared (plastic sinkage, yield
pressure). The speed: the wheels' peripheral speed R omega is the vehicle's ``speed`` (Table 2) and G travels at
V = kappa R omega (eqs 3, 4); a towed wheel spins freely. Each time step is one force evaluation over the wheels'
windows and one semi-implicit Euler step; a row of the time series is the mean over the steps of a cell's travel.
NumPy steps it on the host; a Warp or Taichi backend on its device (``kernels/scm_shells.DeviceVehicles``), each
row's steps one captured graph.

    traverse = ScmTraverse(scene)          # the scene's run.model = "scm", its [scm] table
    result = traverse.run(progress=...)    # a TraverseResult, as the grid's traverse gives
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pandas as pd

from terrasim.analytic import laws
from terrasim.analytic.scm import scm_soil_under_law
from terrasim.errors import InputError
from terrasim.kernels.backends.numpy_backend import OPS
from terrasim.kernels.physics import scm_node as S
from terrasim.kernels.physics import scm_vehicle as V
from terrasim.scene.scene import Scene, default_start
from terrasim.simulation.bulldozing import VolumeLedger
from terrasim.kernels.physics import scm_rig_step as R
from terrasim.simulation.scm_rig import GRAVITY, host_nodes, host_one_over_b, soil_values, store_nodes
from terrasim.simulation.outputs import settled_distance
from terrasim.simulation.traverse import TraverseResult, immobilised_reason
from terrasim.vehicle.equilibrium import effort_verdict
from terrasim.vehicle.geometry import Layout

WINDOW_MARGIN = 2  # node columns a wheel's window reaches beyond its rim on each side
TOWED_BISECTIONS = 16  # a towed wheel's spin to 2^-16 of its bracket a step (the device's 4 rounds of 16)


def scm_vehicle_time_step_limit(mass: float, pitch_inertia: float, elastic_K: float, wheels, along) -> float:
    """The largest time step the body's heave and pitch stay stable at (symplectic Euler: dt < 2 / omega_n) on the
    stiffest springs the soil can be, K over each wheel's whole footprint 2 R B [s]."""
    springs = [elastic_K * 2.0 * wheel.radius * wheel.width for wheel in wheels]
    heave = sum(springs) / mass
    pitch = sum(k * a * a for k, a in zip(springs, along)) / pitch_inertia
    return 2.0 / math.sqrt(max(heave, pitch))


class ScmTraverse:
    """The scene's vehicle on SCM's nodes, stepped in time; ``run()`` gives a ``TraverseResult``.

    Supported scenes (else an ``InputError`` naming the field): one soil on a level or constant-slope terrain with a
    flat undeformed surface (no slope profile, features, height map, roughness, patches or soil variation: the
    nodes' normals are the plane's), memory mode, no bulldozing (SCM's nodes keep their own imprint).
    """

    def __init__(self, scene: Scene, *, max_steps: int | None = None, backend=None):
        self.scene = scene
        # a Warp or Taichi backend steps it on its device (float32, ``kernels/scm_shells.DeviceVehicles``), built
        # at the first step (after a resume has set the state); NumPy (or none) on the host (float64)
        self.backend = backend if backend is not None and backend.name in ("warp", "taichi") else None
        self.device = None
        spec, vehicle, options = scene.spec, scene.vehicle, scene.spec.scm
        _check_supported(scene)
        self.soil = scm_soil_under_law(scene.soils[0], options.elastic_K, options.damping_R)
        self.law = S.make_scm_nodes(OPS)
        self.body = V.make_scm_vehicle(OPS)
        self.layout = Layout(spec.drive.layout)
        self.dt, self.bekker_b = float(options.time_step), options.bekker_b
        self.slope = float(spec.terrain.slope_at(0.0))
        self.gravity = (-GRAVITY * math.sin(self.slope), -GRAVITY * math.cos(self.slope))
        per_axle = vehicle.wheels_per_axle
        self.per_axle = per_axle
        self.mass = vehicle.weight / (per_axle * GRAVITY)  # one wheel track's share
        D, e, h = vehicle.wheelbase, vehicle.eccentricity, vehicle.cg_height
        self.front_along, self.rear_along, self.up = 0.5 * D + e * D, -0.5 * D + e * D, -h
        self.hitch_along, self.hitch_up = -vehicle.pull_offset + e * D, vehicle.pull_height - h
        self.pitch_inertia = options.pitch_inertia or self.mass * (0.5 * D) ** 2
        self.wheel_inertia = float(options.wheel_inertia)
        self.soil_values = soil_values(self.soil)
        # a towed wheel's spin bracket: |M| <= R (1 + tan phi) |F_n|, the normal force bounded by 4 m g (landing)
        radius = max(vehicle.front_wheel.radius, vehicle.rear_wheel.radius)
        self.spin_reach = self.dt * radius * (1.0 + self.soil_values["mu"]) * 4.0 * self.mass * GRAVITY \
            / self.wheel_inertia
        self.wheels = (vehicle.front_wheel, vehicle.rear_wheel)
        self.towed = (0.0 if self.layout.front_powered else 1.0, 0.0 if self.layout.rear_powered else 1.0)
        self.slip = float(spec.drive.slip)
        self.peripheral = vehicle.speed  # R omega of a driven (braked) wheel [m/s]
        self.speed = float(laws.travel_ratio(self.slip)) * self.peripheral  # V of G, eqs 3, 4
        limit = scm_vehicle_time_step_limit(self.mass, self.pitch_inertia, self.soil.elastic_K, self.wheels,
                                            (self.front_along, self.rear_along))
        if not 0.0 < self.dt < limit:
            raise InputError("scm.time_step", self.dt, f"in (0, {limit:.4g}) s: below the body's heave and pitch "
                             "stability limit 2 / omega_n, on springs of K over each wheel's footprint 2 R B")
        cell = spec.terrain.cell_size
        self.cell = cell
        ny, nx = scene.heights.shape
        self.xs = (np.arange(nx) + 0.5) * cell
        self.ys = (np.arange(ny) + 0.5) * cell - 0.5 * spec.terrain.width
        # the wheels' centre plane on the node row nearest the terrain's middle (half a cell off it where the rows
        # are even), as a rig's bin holds a row under it: its patch then spans whole rows either side
        self.track_y = float(self.ys[ny // 2])
        self.start = default_start(scene)
        self.distance = float(spec.run.distance)
        self.full_count = int(math.ceil(self.distance / (self.speed * self.dt) - 1e-9))
        # a row of the time series a cell's travel (its mean); max_steps counts rows, as the grid traverse's steps
        self.row_every = max(int(round(cell / (self.speed * self.dt))), 1)
        self.count = self.full_count if max_steps is None else min(self.full_count, int(max_steps) * self.row_every)
        level0 = np.broadcast_to(scene.heights, (1, ny, nx)).astype(float)
        self.level0 = level0
        self.state = dict(level=level0.copy(), sinkage_plastic=np.zeros_like(level0),
                          sigma_yield=np.zeros_like(level0), shear_displacement=np.zeros_like(level0))
        x_g = self.x_start = self.start - self.rear_along  # G's x at the start; step k puts it at x_start + V dt k
        pitch = math.asin((vehicle.front_wheel.radius - vehicle.rear_wheel.radius) / D)
        z_g = vehicle.rear_wheel.radius - self.body.body_offset(pitch, self.rear_along, self.up)[1]
        omega = [self.peripheral / wheel.radius for wheel in self.wheels]
        if self.towed[0]:  # a towed wheel starts rolling without slip
            omega[0] = self.speed / vehicle.front_wheel.radius
        if self.towed[1]:
            omega[1] = self.speed / vehicle.rear_wheel.radius
        self.body_state = np.array([[x_g, z_g, pitch, 0.0, 0.0, *omega]])
        self.rows, self.frames = [], []
        self.step, self.sums, self.taken = 0, {}, 0  # the steps taken; the running sums of the row being made
        self.status, self.reason = None, ""
        self._started, self._before = time.perf_counter(), 0.0  # seconds run before a resume

    # one time step -------------------------------------------------------------------------------------------------
    def _centres(self):
        """Each wheel's centre (x, z, v_x, v_z), arrays over the worlds."""
        b = self.body_state.T
        return [self.body.wheel_centre(b[V.BODY_X], b[V.BODY_Z], b[V.BODY_PITCH], b[V.BODY_VZ],
                                       b[V.BODY_PITCH_RATE], self.speed, along, self.up)
                for along in (self.front_along, self.rear_along)]

    def _wheel_contact(self, wheel, centre, omega, towed: float) -> tuple:
        """One wheel's nodes for one step (its window's state updated in place): the soil's force (x, z) and moment
        about +y on it, and its patch's b; the nodes evaluated at a driven wheel's ``omega``, a towed wheel's at its
        spin by backward Euler, I_w (omega' - omega) / dt = M(omega') (``_towed_spin``)."""
        cx, cz, vx, vz = centre
        radius, cell = wheel.radius, self.cell
        reach = int(math.ceil(radius / cell)) + WINDOW_MARGIN
        i0 = max(int(np.floor(np.min(cx) / cell)) - reach, 0)
        i1 = min(int(np.floor(np.max(cx) / cell)) + reach + 1, len(self.xs))
        window = (slice(None), slice(None), slice(i0, i1))
        x = np.broadcast_to(self.xs[i0:i1], (len(cx), len(self.ys), i1 - i0))
        y = np.broadcast_to(self.ys[None, :, None], x.shape)
        state, worlds = self.state, len(cx)
        world = lambda a: np.broadcast_to(np.asarray(a, dtype=float), (worlds,))[:, None, None]  # noqa: E731
        hit, bottom = self.law.ray_hit(x, y, state["level"][window], world(cx), self.track_y, world(cz), radius,
                                       wheel.width, S.TEST_HEIGHT_UP, S.TEST_HEIGHT_DOWN)
        one_over_b = host_one_over_b(self.law, hit, x, y, wheel.width, self.bekker_b == "fixed")

        def nodes(spin):
            return host_nodes(self.law, self.soil_values, x, cell, self.level0[window], 0.0, 1.0, world(cx),
                              world(cz), world(vx), world(vz), world(spin), world(one_over_b), self.dt, hit, bottom,
                              state, window)

        spin = self._towed_spin(nodes, np.asarray(omega, dtype=float)) if towed else np.asarray(omega, dtype=float)
        node = nodes(spin)
        store_nodes(state, window, node)
        fx, fz, my = (np.asarray(node[f]).sum(axis=(1, 2)) for f in (S.NODE_FORCE_X, S.NODE_FORCE_Z,
                                                                      S.NODE_MOMENT_Y))
        if towed:  # the moment that turned it: where its spin sits on a jump of M (a node column's sliding turning
            my = self.wheel_inertia * (spin - omega) / self.dt  # over), the value between the jump's two sides
        return fx, fz, my, 1.0 / np.maximum(one_over_b, 1e-12), spin

    def _towed_spin(self, nodes, omega: np.ndarray) -> np.ndarray:
        """A towed wheel's spin at the step's end, backward Euler: the root of I_w (w - omega) / dt - M(w), M the
        nodes' moment at spin w (decreasing in w: a faster rim slides back and the soil's shear holds it), by
        bisection within omega +- ``spin_reach`` (the device narrows the same bracket by multisection,
        ``scm_vehicle_step``). Explicit in the soil's moment, a wheel chatters about its rolling speed once
        dt |dM/dw| exceeds its inertia (docs/model.md §8.5)."""
        moment = lambda spin: np.asarray(nodes(spin)[S.NODE_MOMENT_Y]).sum(axis=(1, 2))  # noqa: E731
        low, high = omega - self.spin_reach, omega + self.spin_reach
        for _ in range(TOWED_BISECTIONS):
            middle = 0.5 * (low + high)
            above = self.wheel_inertia * (middle - omega) / self.dt > moment(middle)  # the root lies below middle
            low, high = np.where(above, low, middle), np.where(above, middle, high)
        return 0.5 * (low + high)

    def _step(self) -> dict:
        """One time step of every world: the wheels' contact, the body's step; the step's values."""
        b = self.body_state.T
        spins = (b[V.BODY_OMEGA_FRONT], b[V.BODY_OMEGA_REAR])
        centres = self._centres()
        forces = []
        for wheel, centre, spin, towed in zip(self.wheels, centres, spins, self.towed):
            forces.append(self._wheel_contact(wheel, centre, spin, towed))
        (ffx, ffz, fmy, fb, front_spin), (rfx, rfz, rmy, rb, rear_spin) = forces
        new = self.body.body_step(
            self.mass, self.pitch_inertia, self.wheel_inertia, *self.gravity, self.front_along, self.up,
            self.rear_along, self.up, self.hitch_along, self.hitch_up, *self.towed, self.dt, self.speed, self.x_start,
            float(self.step + 1), *(b[k] for k in range(V.BODY_Z, len(V.BODY_FIELDS))), ffx, ffz, fmy, rfx, rfz, rmy)
        self.body_state = np.stack([np.broadcast_to(v, b.shape[1:]) for v in new[:len(V.BODY_FIELDS)]], axis=1)
        return dict(front_fx=ffx, front_fz=ffz, front_my=fmy, rear_fx=rfx, rear_fz=rfz, rear_my=rmy,
                    pull=np.asarray(new[-1]), front_b=fb, rear_b=rb, front_x=centres[0][0], front_z=centres[0][1],
                    rear_x=centres[1][0], rear_z=centres[1][1], pitch=b[V.BODY_PITCH], omega_front=front_spin,
                    omega_rear=rear_spin)

    # the run -------------------------------------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.status is not None

    def advance(self) -> None:
        """Time steps to the next row of the time series (a cell's travel, or the run's last step); the run's end
        (complete, max-steps, immobilised, lift-off) sets ``status``."""
        if not self.frames:
            self._frame(0.0)
        if self.backend is not None:
            self._advance_on_device()
        while self.backend is None and self.step < self.count:
            values = self._step()
            self.step += 1
            self.taken += 1
            for key, value in values.items():
                self.sums[key] = self.sums.get(key, 0.0) + float(np.ravel(value)[0])
            if self.taken == self.row_every or self.step == self.count:
                self._row(self.step, {key: value / self.taken for key, value in self.sums.items()})
                self.sums, self.taken = {}, 0
                break
        if self.step >= self.count and self.status is None:
            full = self.count == self.full_count
            self.status, self.reason = ("complete", "") if full else (
                "max-steps", f"stopped at max_steps = {len(self.rows)} rows: {self.count} of {self.full_count} "
                "time steps run")
        if len(self.rows) % self.scene.spec.run.frame_every == 0 or self.done:
            self._frame(self.step * self.dt)

    def _advance_on_device(self) -> None:
        """The next row's steps on the device (captured as one graph, replayed for every full row), its means
        read back."""
        from terrasim.kernels.physics import scm_vehicle_step as VS

        if self.device is None:
            self.device = self._device_vehicles()
        steps = min(self.row_every, self.count - self.step)
        self.device.advance(steps, steps)
        self.step += steps
        data = self.device.read(state=False)
        means = data["rows"][self.step // self.row_every - 1, 0] if steps == self.row_every else \
            data["row_sums"][0] / steps
        self.body_state = data["body"][:, :len(V.BODY_FIELDS)].astype(float)
        self._row(self.step, dict(zip(VS.STEP_VALUES, (float(v) for v in means))))

    def _device_vehicles(self, worlds: int = 1):
        """The device's tables for this traverse from its present state: one world, or ``worlds`` copies of it (a
        benchmark's batch)."""
        from terrasim.kernels import scm_shells as D
        from terrasim.kernels.physics import scm_vehicle_step as VS

        rig = dict(self.soil_values, dt=self.dt, test_up=S.TEST_HEIGHT_UP, test_down=S.TEST_HEIGHT_DOWN,
                   fixed_b=float(self.bekker_b == "fixed"), cell_size=self.cell, normal_z=1.0, x0=float(self.xs[0]))
        vehicle = dict(mass=self.mass, pitch_inertia=self.pitch_inertia, wheel_inertia=self.wheel_inertia,
                       gravity_x=self.gravity[0], gravity_z=self.gravity[1], front_along=self.front_along,
                       rear_along=self.rear_along, up=self.up, hitch_along=self.hitch_along, hitch_up=self.hitch_up,
                       front_towed=self.towed[0], rear_towed=self.towed[1], dt=self.dt, speed=self.speed,
                       row_every=float(self.row_every), spin_reach=self.spin_reach, x_start=self.x_start)
        body = np.zeros((1, VS.BODY_COUNT))
        body[:, :len(V.BODY_FIELDS)], body[:, VS.BODY_STEP] = self.body_state, float(self.step)
        wheel = np.zeros((2, R.WHEEL_COUNT))
        for q, spec in enumerate(self.wheels):
            wheel[q, R.WHEEL_RADIUS], wheel[q, R.WHEEL_WIDTH] = spec.radius, spec.width
        window = R.window_columns(max(w.radius for w in self.wheels), self.cell)
        rows = int(math.ceil(self.full_count / self.row_every))
        tile = lambda table: np.tile(table, (worlds,) + (1,) * (table.ndim - 1))  # noqa: E731
        device = D.DeviceVehicles(self.backend, np.array([rig.get(name, 0.0) for name in R.RIG_FIELDS]),
                                  tile(np.array([[vehicle[name] for name in VS.VEHICLE_FIELDS]])), tile(body),
                                  tile(wheel), self.ys - self.track_y, tile(self.state["level"]), window, rows)
        device.set_state({name: tile(value) for name, value in self.state.items()})
        return device

    def device_batch(self, worlds: int):
        """``worlds`` copies of this traverse's vehicle on its backend's device (``DeviceVehicles``), each on its
        own node grid: what a batch of vehicles costs a step (``python -m benchmarks scm-rig``)."""
        if self.backend is None:
            raise InputError("backend", "numpy", "warp or taichi (a batch of vehicles steps on a device)")
        return self._device_vehicles(worlds)

    def _host_state(self) -> dict:
        """The nodes' state as host arrays (read back from the device where it steps there)."""
        if self.device is not None:
            self.state = {k: v.astype(float) for k, v in self.device.read(state=True)["state"].items()}
        return self.state

    def checkpoint(self) -> ScmCheckpoint:
        """Everything needed to go on from here (host data)."""
        self._host_state()
        return ScmCheckpoint(self.step, self.body_state.copy(), {k: v.copy() for k, v in self.state.items()},
                             list(self.rows), list(self.frames), time.perf_counter() - self._started + self._before)

    @classmethod
    def resume(cls, scene: Scene, checkpoint: ScmCheckpoint, *, max_steps: int | None = None,
               backend=None) -> ScmTraverse:
        traverse = cls(scene, max_steps=max_steps, backend=backend)
        traverse.step, traverse.body_state = checkpoint.step, np.array(checkpoint.body_state, dtype=float)
        traverse.state = {k: np.array(v, dtype=float) for k, v in checkpoint.state.items()}
        traverse.rows, traverse.frames, traverse._before = list(checkpoint.rows), list(checkpoint.frames), \
            checkpoint.seconds
        return traverse

    def stop(self, status: str, reason: str) -> None:
        self.status, self.reason = status, reason

    def _row(self, step: int, mean: dict) -> None:
        """A row of the time series: the means over the steps since the last (per axle: a wheel's times the
        wheels on it), the verdict, and whether the run stops here. T_f + T_r is T_D only where the loads carry
        W cos beta (steady rolling): while the body heaves they differ by (W_f + W_r) tan beta - W sin beta."""
        wheels, slope = self.per_axle, self.slope
        front, rear = self.scene.vehicle.front_wheel, self.scene.vehicle.rear_wheel
        front_load, rear_load = wheels * mean["front_fz"], wheels * mean["rear_fz"]
        effort_front = wheels * mean["front_fx"] - front_load * math.tan(slope)  # eqs 5, 22, 29's form
        effort_rear = wheels * mean["rear_fx"] - rear_load * math.tan(slope)
        effort = wheels * (mean["front_fx"] + mean["rear_fx"]) - self.scene.vehicle.weight * math.sin(slope)
        surface = lambda x: float(np.interp(x, self.xs, self.level0[0, self.level0.shape[1] // 2]))  # noqa: E731
        sinkage_front = front.radius - (mean["front_z"] - surface(mean["front_x"]))
        sinkage_rear = rear.radius - (mean["rear_z"] - surface(mean["rear_x"]))
        slip = lambda omega, radius: float(laws.slip_of_speeds(self.speed, radius * omega))  # noqa: E731  eqs 3, 4
        braking = self.layout.braking
        verdict = str(effort_verdict(effort, braking))
        travelled = mean["rear_x"] - self.start
        row = {
            "step": len(self.rows), "time_s": step * self.dt, "distance_m": travelled, "rear_x_m": mean["rear_x"],
            "front_x_m": mean["front_x"], "slope_rad": slope, "slip": self.slip, "front_load_N": front_load,
            "rear_load_N": rear_load, "inclination_rad": mean["pitch"], "sinkage_front_m": sinkage_front,
            "sinkage_rear_m": sinkage_rear, "recovery_front_m": np.nan, "recovery_rear_m": np.nan,
            "total_sinkage_m": sinkage_rear,
            "slip_front": slip(mean["omega_front"], front.radius), "slip_rear": slip(mean["omega_rear"], rear.radius),
            "torque_front_Nm": -wheels * mean["front_my"], "torque_rear_Nm": -wheels * mean["rear_my"],  # an axle's
            "effort_front_N": effort_front, "effort_rear_N": effort_rear, "effective_effort_N": effort,
            "pull_N": wheels * mean["pull"], "bekker_b_front_m": mean["front_b"], "bekker_b_rear_m": mean["rear_b"],
            "status": "ok", "reason": "", "verdict": verdict,
            "axle_height_front_m": mean["front_z"], "axle_height_rear_m": mean["rear_z"],
        }
        self.rows.append(row)
        if min(front_load, rear_load) <= 0.0:
            axle = "front" if front_load <= 0.0 else "rear"
            self.stop("lift-off", f"the {axle} wheels left the ground (no load on them over a cell's travel): the "
                      "pull's and the torques' moment exceeds the weight's")
            return
        if verdict in ("cannot-climb", "slides") and travelled >= settled_distance(self.scene) and \
                self.scene.spec.run.stop_when_immobilised:  # the rear in the front's steady rut
            self.stop("immobilised", immobilised_reason(verdict, slope))

    def _frame(self, time_s: float) -> None:
        b = self.body_state[0]
        rear_x = b[V.BODY_X] + self.body.body_offset(b[V.BODY_PITCH], self.rear_along, self.up)[0]
        front_x = b[V.BODY_X] + self.body.body_offset(b[V.BODY_PITCH], self.front_along, self.up)[0]
        self.frames.append((time_s, float(rear_x), float(front_x), self._host_state()["level"][0].copy()))

    def result(self) -> TraverseResult:
        """Everything the run produced (host arrays), as the grid traverse's."""
        seconds = time.perf_counter() - self._started + self._before
        state, level0 = {k: v[0] for k, v in self._host_state().items()}, self.level0[0]
        # the deepest the node was pressed: its plastic sinkage plus the elastic part at its yield pressure
        deepest = np.where(state["sigma_yield"] > 0.0, state["sinkage_plastic"] + state["sigma_yield"]
                           / self.soil.elastic_K, 0.0)
        final = dict(height=state["level"], sinkage_max=deepest, pressure_max=state["sigma_yield"],
                     recovery=state["level"] - (level0 - deepest) * (deepest > 0.0) - level0 * (deepest <= 0.0),
                     displaced=np.zeros_like(level0))
        times, rears, fronts, heights = zip(*self.frames)
        cell = self.cell
        ledger = VolumeLedger()  # SCM's nodes compact: nothing displaced
        ledger.close(level0, state["level"], cell)
        return TraverseResult(
            timeseries=pd.DataFrame(self.rows), frames_height=np.stack(heights), frames_time=np.array(times),
            frames_rear_x=np.array(rears), frames_front_x=np.array(fronts), final_state=final,
            height_initial=self.scene.heights, soil_index=self.scene.soil_index, cell_size=cell, origin=(0.0, 0.0),
            status=self.status or "interrupted", reason=self.reason, volume=ledger.summary(), seconds=seconds,
            steps_per_second=len(self.rows) / seconds if seconds > 0 else float("nan"))  # rows, as the grid's steps


@dataclasses.dataclass
class ScmCheckpoint:
    """Everything an SCM traverse needs to continue from ``step`` as if it had not stopped (host data). Taken at a
    row's end, so no partial row's sums are carried."""

    step: int  # time steps taken
    body_state: np.ndarray  # (worlds, BODY_FIELDS)
    state: dict  # the nodes' arrays (worlds, ny, nx)
    rows: list
    frames: list  # (time, rear x, front x, level (ny, nx))
    seconds: float  # wall time run so far


def run_scm_traverse(scene: Scene, backend=None, *, progress=None, should_stop=None, max_steps: int | None = None,
                     resume: ScmCheckpoint | None = None, on_checkpoint=None, checkpoint_every: int = 25
                     ) -> TraverseResult:
    """``run_traverse``'s contract for SCM's time-stepped traverse (on ``backend``'s device for Warp and Taichi, on
    the host for NumPy or none):
    ``progress(row, rows)`` after each row, ``should_stop()`` ends it early (``interrupted``), ``max_steps`` rows,
    ``on_checkpoint`` every ``checkpoint_every`` rows, ``resume`` from one to the same result."""
    traverse = ScmTraverse(scene, max_steps=max_steps, backend=backend) if resume is None else \
        ScmTraverse.resume(scene, resume, max_steps=max_steps, backend=backend)
    rows = int(math.ceil(traverse.count / traverse.row_every))
    while not traverse.done:
        traverse.advance()
        if progress:
            progress(len(traverse.rows) - 1, rows - 1)
        if traverse.done:
            break
        if should_stop and should_stop():
            traverse.stop("interrupted", "stopped before the end of the run")
            break
        if on_checkpoint and len(traverse.rows) % checkpoint_every == 0:
            on_checkpoint(traverse.checkpoint())
    return traverse.result()


def check_plane_terrain(scene: Scene, model: str) -> None:
    """What a time-stepped traverse on its own soil (``run.model`` = ``model``: scm, particles) takes: one soil on
    a level or constant-slope plane, memory mode, a constant slip, no bulldozing; refused otherwise naming the
    field."""
    spec = scene.spec
    terrain = spec.terrain
    for field in ("slope_profile", "height_map", "roughness", "soil_variation"):
        if getattr(terrain, field) is not None:
            raise InputError(f"terrain.{field}", "given", f"none under run.model = {model} (its soil lies on a "
                                                         "plane: a level or constant-slope terrain)")
    for field in ("features", "patches"):
        if getattr(terrain, field):
            raise InputError(f"terrain.{field}", f"{len(getattr(terrain, field))} given", "none under run.model = "
                             f"{model} (one soil on a flat surface)")
    if spec.drive.soil_mode != "memory":
        raise InputError("drive.soil_mode", spec.drive.soil_mode, f"memory under run.model = {model} (both wheels "
                                                                   "on the one soil)")
    if spec.drive.schedule is not None:
        raise InputError("drive.schedule", "given", f"a constant drive.slip under run.model = {model}")
    if spec.bulldozing.enabled:
        raise InputError("bulldozing.enabled", True, f"false under run.model = {model} (its soil keeps or moves "
                                                     "its own)")


def _check_supported(scene: Scene) -> None:
    """What SCM's traverse takes, refused otherwise naming the field."""
    check_plane_terrain(scene, "scm")
    terrain = scene.spec.terrain
    vehicle, cell = scene.vehicle, terrain.cell_size
    # the device's windows (``scm_rig_step.window_start``): each the larger wheel's length, from two cells behind
    # the rim, clamped at the grid's start; the rear's must end a cell (the pitch's sway) before the front's begins
    radius = max(vehicle.front_wheel.radius, vehicle.rear_wheel.radius)
    window = R.window_columns(radius, cell)
    window_start = R.make_scm_rig_step(OPS).window_start
    first = lambda x: int(window_start(x, radius, cell, 0.5 * cell))  # noqa: E731
    start = default_start(scene)
    if first(start) + window + 1 > first(start + vehicle.wheelbase):
        least = (first(start) + window + 3) * cell + radius + 0.5 * cell - start  # where first(front) clears it
        raise InputError("vehicle.wheelbase", vehicle.wheelbase, f">= {least:.4g} m under run.model = scm at {cell:g}"
                         " m cells from this start (the wheels' node windows, each the larger wheel's 2 R + 5 cells, "
                         "may not overlap)")


__all__ = ["ScmCheckpoint", "ScmTraverse", "check_plane_terrain", "run_scm_traverse", "scm_vehicle_time_step_limit"]
