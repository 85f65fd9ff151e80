"""Many vehicles traversing their own terrains at once: the batched traverse (``kind = "traverse"`` sweeps, and
``terrasim run`` as the batch of one).

Every world has its own terrain (heights, soil map), vehicle, layout and slip schedule; all advance together, a
step for all worlds at once (``terrasim.kernels.physics.batch_step``): a fixed number of Newton steps of every
world's equilibrium, each one contact launch over all worlds' slots, warm-started from the world's last step; the
wheels' and vehicle's numbers; the ruts (one soil-update launch); the advance. The per-world procedures are
kernels too (``terrasim.kernels.batch_shells``), and a step's fixed launch sequences are replayed as captured graphs
where the backend captures (Warp on a GPU): the host waits once a step, to read each world's status. A
world whose Newton steps did not converge is solved again by the robust host solver (``VehicleSolver`` over
``GridWheel``s, as ``Traverse`` does), which also says why where there is no equilibrium (lift-off, a wheel that
sinks past its radius); a world that ends is masked with its status and reason, and the others go on.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import time
import types

import numpy as np
import pandas as pd

from terrasim.analytic import WheelOptions
from terrasim.analytic.wheel import bekker_sinkage_estimate
from terrasim.errors import InputError
from terrasim.kernels import layout as L
from terrasim.kernels.backends.base import Graphs, WheelBatch
from terrasim.kernels.batch_shells import shells_for
from terrasim.kernels.grid_wheel import GridWheel
from terrasim.kernels.physics import batch_bulldozing as D
from terrasim.kernels.physics import batch_step as B
from terrasim.kernels.physics import vehicle_step as V
from terrasim.kernels.physics.resultants import BALANCE_CODES, FORCE_ANGLE_CODES
from terrasim.kernels.terrain import TerrainModel, TerrainState, build_terrain
from terrasim.scene.scene import Scene, default_start
from terrasim.simulation import bulldozing
from terrasim.simulation.traverse import TraverseResult
from terrasim.vehicle.equilibrium import STATUS_OK, VehicleSolver
from terrasim.vehicle.geometry import Layout

ITERATIONS = 3  # Newton steps a traverse step (from the last step's solution: float32's resolution in 2)
FIRST_ITERATIONS = 25  # at the first step, from Bekker's sinkage and the static load share
MORE_ITERATIONS = 2  # a block of Newton steps more where a world has not converged (a rut's start, a ditch's
# edge, rough ground under a braked wheel); the others are held meanwhile
MORE_BLOCKS = 16  # at most this many blocks a step, then the robust host solve
LEVEL = 1e-6  # |slope| [rad] below which the ground is called level in messages
IMMOBILISED = {B.STATUS_CANNOT_CLIMB: "T_D < 0: the vehicle cannot {where} at the commanded slip (its resistance "
                                      "exceeds its thrust)",
               B.STATUS_SLIDES: "T_B > 0: the brakes cannot hold the vehicle on this slope"}


class BatchTraverse:
    """Worlds (one ``Scene`` each, all on terrains of one grid) traversing together, a step at a time.

    Args:
        scenes: the worlds' scenes (their own terrain, soils, vehicle, layout, slip schedule), on one grid (cell
            size, length, width) with one ``run.samples``; memory soil mode, no bulldozing.
        backend: the kernel backend.
        max_steps: stop every world after this many steps.
        frames_for: the worlds whose surface frames are kept (default: all).
        iterations: Newton steps a traverse step.
        more_iterations, more_blocks: where a world has not converged, blocks of this many Newton steps more for
            it alone, at most ``more_blocks`` of them, before its robust host solve.
        on_device: the per-world procedures as the backend's kernels (default: Warp's and Taichi's, on any
            device); False: NumPy on the host.
        profile: time each stage (``timings``, seconds), waiting for the device after each (benchmarks only).
    """

    def __init__(self, scenes: list[Scene], backend, *, max_steps: int | None = None, frames_for=None,
                 iterations: int = ITERATIONS, more_iterations: int = MORE_ITERATIONS, more_blocks: int = MORE_BLOCKS,
                 on_device: bool | None = None, profile: bool = False):
        check_batch(scenes)
        self.scenes, self.backend, self.iterations = list(scenes), backend, int(iterations)
        self.more_iterations, self.more_blocks = int(more_iterations), int(more_blocks)
        first = scenes[0].spec
        self.worlds, self.cell_size, self.samples = len(scenes), first.terrain.cell_size, first.run.samples
        soils = _soil_union(scenes)
        self.heights = np.stack([scene.heights for scene in scenes])
        self.soil_index = np.stack([_union_index(scene, soils) for scene in scenes])
        self.model, self.state = build_terrain(backend, length=first.terrain.length, width=first.terrain.width,
                                               cell_size=self.cell_size, soils=soils, soil_index=self.soil_index,
                                               height=self.heights)
        self.counts = np.array([_step_count(scene, max_steps) for scene in scenes])
        self.full_counts = np.array([_step_count(scene, None) for scene in scenes])
        self.frames_for = set(range(self.worlds)) if frames_for is None else set(frames_for)
        self.shells = shells_for(backend, on_device)
        self.bulldozes = any(scene.spec.bulldozing.enabled for scene in scenes)
        self.tables = self._tables(backend)
        # what each step recorded: every world's output row, which worlds were running, their step, and the robust
        # solver's words where a world found no equilibrium ((record, world) -> (status, reason))
        self.records = types.SimpleNamespace(outputs=[], running=[], steps=[], failed={})
        self._braking = np.array([Layout(scene.spec.drive.layout).braking for scene in scenes])
        self.frames = [[] for _ in range(self.worlds)]
        self.status = np.full(self.worlds, "", dtype=object)  # "" while running
        self.reason = np.full(self.worlds, "", dtype=object)
        self.fallbacks = 0  # worlds solved again by the host's robust solver
        self.rounds = 0  # Newton steps (contact launches) taken
        self._failed = {}  # world -> (status, reason) of a robust solve that found no equilibrium this step
        self.profile, self.timings = profile, collections.defaultdict(float)
        self._graphs = Graphs(backend)  # the step's fixed launch sequences (``_launched``)
        self._started = time.perf_counter()
        self._start()

    # --- tables --------------------------------------------------------------------------------------------------
    def _tables(self, backend) -> types.SimpleNamespace:
        """The batch's tables, where the shells run (host or device)."""
        shells, worlds, scenes = self.shells, self.worlds, self.scenes
        motion = np.zeros((worlds, B.MOTION_COUNT))
        for w, scene in enumerate(scenes):
            start = default_start(scene)
            motion[w, B.MOTION_REAR_X], motion[w, B.MOTION_FRONT_X] = start, start + scene.vehicle.wheelbase
        motion[:, B.MOTION_RESIDUAL], motion[:, B.MOTION_BEST], motion[:, B.MOTION_TRUST] = B.UNSEEN, B.UNSEEN, 1.0
        slots, ruts = B.SLOT_COUNT * worlds, B.RUT_SLOTS * worlds
        host = shells.array
        device_model = shells.device
        return types.SimpleNamespace(
            vehicle=host(np.stack([_vehicle_row(scene, count) for scene, count in zip(scenes, self.counts)])),
            motion=host(motion), unknowns=host(np.zeros((worlds, V.UNKNOWN_COUNT))),
            delta=host(np.zeros((worlds, V.UNKNOWN_COUNT))), output=host(np.zeros((worlds, B.OUTPUT_COUNT))),
            slips=host(np.stack([_slip_schedule(scene, self.counts.max()) for scene in scenes])),
            slopes=host(np.stack([_slope_profile(scene, self.model) for scene in scenes])),
            soil_index=self.model.soil_index if device_model else self.soil_index,
            soil_table=self.model.soil_table if device_model else backend.to_numpy(self.model.soil_table),
            contact_wheel=host(np.zeros((slots, L.WHEEL_COLUMNS))),
            contact_window=host(np.zeros((slots, 2)), integer=True),
            rut_wheel=host(np.zeros((ruts, L.WHEEL_COLUMNS))), rut_window=host(np.zeros((ruts, 2)), integer=True),
            sums=backend.zeros((slots, L.CONTRIBUTION_COUNT)) if device_model else None,
            window=_window_cells(scenes, self.cell_size),
            # bulldozing's: each world's rule, its ledger [m^3], its columns' shares, the heights before the ruts
            bulldoze=host(np.stack([_bulldoze_row(scene) for scene in scenes])),
            ledger=host(np.zeros((worlds, D.LEDGER_COUNT))),
            shares=host(np.zeros((worlds, self.model.cell_count_x, D.SHARE_COUNT))) if self.bulldozes else None,
            kept=host(np.zeros((worlds, self.model.cell_count_y, self.model.cell_count_x)))
            if self.bulldozes else None)

    def _host(self, name: str) -> np.ndarray:
        return self.shells.host(getattr(self.tables, name))

    @contextlib.contextmanager
    def _stage(self, name: str):
        """Time a stage where profiling (the device waited for on both sides), else nothing."""
        if not self.profile:
            yield
            return
        self.backend.synchronize()
        started = time.perf_counter()
        yield
        self.backend.synchronize()
        self.timings[name] += time.perf_counter() - started

    def _set(self, name: str, values: np.ndarray) -> None:
        table = getattr(self.tables, name)
        if self.shells.device:
            self.backend.assign(table, values)
        else:
            table[...] = values

    # --- the step ------------------------------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return bool(np.all(self.status != ""))

    def step(self) -> None:
        """Every running world one step: solve, record, leave the ruts, advance."""
        t = self.tables
        self._solve(self.iterations)
        with self._stage("host: rows, frames, statuses"):
            motion = self._host("motion")
            self._record(motion)
        with self._stage("soil update"):
            self._launched("ruts", self._ruts)
        with self._stage("host: rows, frames, statuses"):
            self._frames(motion)
            self._end_worlds(motion)
        with self._stage("procedures"):
            self.shells.advance(self.worlds, self.cell_size, t.vehicle, t.slips, t.slopes, t.motion, self.worlds,
                                t.motion)

    def _ruts(self) -> None:
        """Every world's wheels' ruts left in its terrain (the windows are apart: in place), then, where a world
        bulldozes, the soil they displaced on its berms and ahead."""
        t = self.tables
        self.shells.place_ruts(self.worlds, self.cell_size, t.vehicle, t.motion, t.unknowns, self.worlds, t.motion,
                               t.rut_wheel, t.rut_window)
        wheels = WheelBatch(self._device_table(t.rut_wheel), self._device_table(t.rut_window, integer=True),
                            (B.RUT_SLOTS * self.worlds, *t.window), self.samples)
        if not self.bulldozes:
            self.backend.leave_rut(self.model, self.state, self.state, wheels)
            return
        ny, nx = self.model.cell_count_y, self.model.cell_count_x
        self.shells.keep_row((self.worlds, ny), self._grid("height"), nx, t.kept)
        self.backend.leave_rut(self.model, self.state, self.state, wheels)
        height, displaced = self._grid("height"), self._grid("displaced")
        self.shells.bulldoze_column((self.worlds, nx), self.cell_size, t.vehicle, t.bulldoze, t.kept, height,
                                    displaced, ny, height, displaced, t.shares)
        self.shells.bulldoze_ahead(self.worlds, self.cell_size, t.vehicle, t.bulldoze, t.motion, t.ledger, height,
                                   displaced, t.shares, ny, nx, t.ledger, height, displaced)
        if not self.shells.device:  # the host's copies back into the terrain
            self.backend.assign(self.state.height, height)
            self.backend.assign(self.state.displaced, displaced)

    def _grid(self, name: str):
        """A terrain state array where the shells run: the device's own, or a host copy (written back after)."""
        array = getattr(self.state, name)
        return array if self.shells.device else np.array(self.backend.to_numpy(array), dtype=float)

    def _launched(self, key, launches) -> None:
        """``launches()``, a fixed sequence of device launches on the batch's own tables: run plainly the first
        time (the kernels' compile, the allocations), then captured as a graph and replayed where the backend
        captures (Warp's schedule ``capture_graphs``; not while profiling, whose stages wait for the device)."""
        self._graphs.launch(key, launches, capture=self.shells.device and not self.profile)

    def _start(self) -> None:
        """Every world at its start: the axles where they stand, its first conditions, and its unknowns from
        Bekker's sinkage and the static share of the load (the first step's Newton steps go on from there)."""
        t = self.tables
        self.shells.conditions(self.worlds, self.cell_size, t.vehicle, t.slips, t.slopes, t.motion, self.worlds,
                               t.motion)
        motion = self._host("motion")
        self._set("unknowns", np.stack([_first_guess(scene, motion[w]) for w, scene in enumerate(self.scenes)]))

    def _solve(self, iterations: int) -> None:
        """Every running world's equilibrium at this step: ``iterations`` Newton steps (``FIRST_ITERATIONS`` at the
        first), blocks of ``more_iterations`` more for the worlds not yet converged (the others held), then the
        robust host solve of those still not."""
        first = not self.records.outputs and not self.rounds
        self._newton(FIRST_ITERATIONS if first else iterations)
        motion = self._host("motion")
        for _ in range(self.more_blocks):  # only those take more steps: the others are held as they are
            waiting = motion[:, B.MOTION_STATUS] == B.STATUS_UNCONVERGED
            if not np.any(waiting):
                break
            motion[waiting, B.MOTION_STATUS] = B.STATUS_RUNNING
            motion = self._only(waiting, motion, lambda: self._newton(self.more_iterations))
        unconverged = np.flatnonzero(motion[:, B.MOTION_STATUS] == B.STATUS_UNCONVERGED)
        if len(unconverged):
            self._solve_left(unconverged, motion)

    def _solve_left(self, unconverged: np.ndarray, motion: np.ndarray) -> None:
        """The robust host solve of the worlds the Newton steps left unconverged."""
        with self._stage("robust host solves"):
            unknowns = self._host("unknowns")
            for w in unconverged:
                self._solve_robustly(int(w), motion, unknowns)
            self._set("unknowns", unknowns)
        solved = np.zeros(self.worlds, dtype=bool)
        solved[unconverged] = True
        motion = self._only(solved, motion, self._finish)
        motion[:, B.MOTION_TRUSTED] = 0.0
        self._set("motion", motion)

    def _only(self, chosen: np.ndarray, motion: np.ndarray, launches) -> np.ndarray:
        """``launches`` with only the ``chosen`` worlds running: the others held, their statuses kept (evaluated
        again, a settled world could flip on a GPU's atomics' rounding). The host's motion table after."""
        kept = motion[:, B.MOTION_STATUS].copy()
        motion[~chosen, B.MOTION_STATUS] = B.STATUS_HELD
        self._set("motion", motion)
        launches()
        motion = self._host("motion")
        motion[~chosen, B.MOTION_STATUS] = kept[~chosen]
        self._set("motion", motion)
        return motion

    def _newton(self, count: int) -> None:
        """``count`` Newton steps of every running world, then its numbers at the solution (one graph)."""
        self._launched(("newton", count), lambda: (self._iterate(count), self._finish()))
        self.rounds += count

    def _iterate(self, count: int) -> None:
        t = self.tables
        for _ in range(count):
            self._contact()
            with self._stage("procedures"):
                self.shells.update(self.worlds, self.cell_size, t.vehicle, t.soil_index, t.soil_table, t.motion,
                                   t.unknowns, t.delta, self._sums(), self.worlds, t.motion, t.unknowns, t.delta)

    def _finish(self) -> None:
        t = self.tables
        self._contact()
        with self._stage("procedures"):
            self.shells.finish(self.worlds, self.cell_size, t.vehicle, t.soil_index, t.soil_table, t.motion,
                               t.unknowns, self._sums(), t.output, self.worlds, t.motion, t.output)

    def _contact(self) -> None:
        """One contact launch over every world's slots (``batch_step.place``)."""
        t = self.tables
        with self._stage("procedures"):
            self.shells.place(self.worlds, self.cell_size, t.vehicle, t.motion, t.unknowns, self.worlds,
                              t.contact_wheel, t.contact_window)
        with self._stage("contact"):
            wheels = WheelBatch(self._device_table(t.contact_wheel),
                                self._device_table(t.contact_window, integer=True),
                                (B.SLOT_COUNT * self.worlds, *t.window), self.samples)
            if self.shells.device:
                self.backend.launch_contact(self.model, self.state, wheels, t.sums)
            else:
                self._host_sums = self.backend.contact(self.model, self.state, wheels)

    def _sums(self):
        return self.tables.sums if self.shells.device else self._host_sums

    def _device_table(self, table, integer: bool = False):
        """A table the kernels read: the device's own, or the host's uploaded."""
        if self.shells.device:
            return table
        return self.backend.from_numpy(table.astype(np.int32) if integer else table, integer=integer)

    # --- what the host does between launches ---------------------------------------------------------------------
    def _record(self, motion: np.ndarray) -> None:
        """Every running world's row of this step (kept as the step's table; rows are built at the end)."""
        records, running = self.records, self.status == ""
        for w in np.flatnonzero(running & (motion[:, B.MOTION_STATUS] == B.STATUS_UNCONVERGED)):
            records.failed[(len(records.outputs), int(w))] = self._failed[int(w)]
        records.outputs.append(self._host("output").astype(np.float32))
        records.running.append(running.copy())
        records.steps.append(np.rint(motion[:, B.MOTION_STEP]).astype(np.int32))

    def world_rows(self, w: int) -> pd.DataFrame:
        """World w's time series, as a single traverse writes it (``Traverse``'s columns)."""
        records = self.records
        taken = [k for k, running in enumerate(records.running) if running[w]]
        if not taken:
            return pd.DataFrame()
        values = np.stack([records.outputs[k][w] for k in taken]).astype(float)
        table = pd.DataFrame(values[:, :-1], columns=list(B.OUTPUT_FIELDS[:-1]))
        effort = table["effective_effort_N"].to_numpy()
        if self._braking[w]:
            verdict = np.where(effort <= 0.0, "holds", "slides")
        else:
            verdict = np.where(effort >= 0.0, "climbs", "cannot-climb")
        status, reason = np.full(len(taken), STATUS_OK, dtype=object), np.full(len(taken), "", dtype=object)
        for row, k in enumerate(taken):
            if (k, w) in records.failed:
                status[row], reason[row] = records.failed[(k, w)]
                table.iloc[row, 6:] = np.nan  # no equilibrium: nothing past the slip
                verdict[row] = ""
        table.insert(0, "step", [int(records.steps[k][w]) for k in taken])
        heights = table.pop("axle_height_front_m"), table.pop("axle_height_rear_m")
        table["status"], table["reason"], table["verdict"] = status, reason, verdict
        table["axle_height_front_m"], table["axle_height_rear_m"] = heights
        return table

    def _end_worlds(self, motion: np.ndarray) -> None:
        """Worlds whose run ends at this step take their status and reason; the others go on."""
        motion = self._host("motion")  # (the soil update's slots moved the written ends)
        ending = np.flatnonzero((self.status == "") & (motion[:, B.MOTION_STATUS] != B.STATUS_RUNNING))
        for w in ending:
            code = int(motion[w, B.MOTION_STATUS])
            if code == B.STATUS_UNCONVERGED:
                self.status[w], self.reason[w] = self._failed.pop(int(w))
            elif code in IMMOBILISED:
                slope = float(motion[w, B.MOTION_SLOPE])
                where = "climb this slope" if slope > LEVEL else "pull on level ground" if slope >= -LEVEL else \
                    "pull down this slope"
                self.status[w], self.reason[w] = "immobilised", IMMOBILISED[code].format(where=where)
            elif self.counts[w] == self.full_counts[w]:
                self.status[w], self.reason[w] = "complete", ""
            else:
                self.status[w] = "max-steps"
                self.reason[w] = f"stopped at max_steps = {self.counts[w]}: {self.counts[w]} of " \
                                 f"{self.full_counts[w]} steps run"
            motion[w, B.MOTION_STATUS] = B.STATUS_ENDED
        if len(ending):
            self._set("motion", motion)

    def _solve_robustly(self, w: int, motion: np.ndarray, unknowns: np.ndarray) -> None:
        """World w solved by ``VehicleSolver`` over ``GridWheel``s on its own terrain (as ``Traverse`` does): its
        unknowns where that finds an equilibrium (trusted by ``finish``), else its status and reason (the world
        ends)."""
        self.fallbacks += 1
        scene, row = self.scenes[w], motion[w]
        model, state = self._world_terrain(w)
        vehicle, options, y = scene.vehicle, WheelOptions(), 0.5 * scene.spec.terrain.width
        front = GridWheel(model, state, vehicle.front_wheel, (row[B.MOTION_FRONT_X], y), options, self.samples)
        rear = GridWheel(model, state, vehicle.rear_wheel, (row[B.MOTION_REAR_X], y), options, self.samples)
        solver = VehicleSolver(vehicle, Layout(scene.spec.drive.layout), front, rear, inclination_from="axles")
        hint = float(unknowns[w, V.UNKNOWN_FRONT_LOAD]) if row[B.MOTION_STEP] > 0 else None
        solved = solver.solve(float(row[B.MOTION_SLOPE]), float(row[B.MOTION_SLIP]), front_load_hint=hint)
        if solved.status[()] != STATUS_OK:
            self._failed[w] = (str(solved.status[()]), str(solved.reason[()]))
            return
        unknowns[w] = [float(solved.front_load), float(solved.wheel_front.axle_height[0]),
                       float(solved.wheel_rear.axle_height[0]), _travel_ratio(float(solved.slip_front)),
                       _travel_ratio(float(solved.slip_rear))]
        row[B.MOTION_STATUS], row[B.MOTION_TRUSTED], row[B.MOTION_RESIDUAL] = B.STATUS_RUNNING, 1.0, B.UNSEEN
        row[B.MOTION_BEST] = B.UNSEEN
        row[B.MOTION_TRUST] = 1.0

    def _world_terrain(self, w: int) -> tuple[TerrainModel, TerrainState]:
        """World w's terrain alone, as a one-world model and state (copies)."""
        backend, model = self.backend, self.model
        row = lambda array: backend.world_copy(array, w % array.shape[0])  # noqa: E731
        alone = dataclasses.replace(model, height_initial=row(model.height_initial),
                                    soil_index=backend.from_numpy(self.soil_index[w][None], integer=True))
        return alone, TerrainState(**{name: row(value) for name, value in self.state.arrays().items()})

    def _frames(self, motion: np.ndarray) -> None:
        """Each framed world's surface every ``run.frame_every`` steps, at its last step and where it stopped."""
        height = None
        for w in sorted(self.frames_for):
            if self.status[w]:
                continue
            step = int(round(motion[w, B.MOTION_STEP]))
            if step % self.scenes[w].spec.run.frame_every == 0 or motion[w, B.MOTION_STATUS] != B.STATUS_RUNNING:
                height = self.backend.to_numpy(self.state.height) if height is None else height
                self.frames[w].append((float(motion[w, B.MOTION_ELAPSED]), float(motion[w, B.MOTION_REAR_X]),
                                       float(motion[w, B.MOTION_FRONT_X]), height[w].copy()))

    # --- checkpoints ---------------------------------------------------------------------------------------------
    def checkpoint(self) -> "BatchCheckpoint":
        """Everything needed to go on from here exactly as if the batch had not stopped (host data)."""
        records = self.records
        return BatchCheckpoint(
            step=len(records.outputs), tables={name: self._host(name).copy() for name in HELD_TABLES},
            state={name: value.copy() for name, value in self.state.to_numpy(self.backend).items()},
            outputs=np.stack(records.outputs) if records.outputs else np.zeros((0, self.worlds, B.OUTPUT_COUNT)),
            running=np.stack(records.running) if records.running else np.zeros((0, self.worlds), dtype=bool),
            steps=np.stack(records.steps) if records.steps else np.zeros((0, self.worlds), dtype=np.int32),
            failed=dict(records.failed), frames=[list(frames) for frames in self.frames], status=self.status.copy(),
            reason=self.reason.copy(), counters=(self.fallbacks, self.rounds))

    def restore(self, checkpoint: "BatchCheckpoint") -> None:
        """The batch at ``checkpoint`` (of this batch's scenes), to go on from there."""
        tables = dict(checkpoint.tables)
        if "ledger" not in tables:  # a checkpoint from before bulldozing was batched: exact for a batch without it
            if self.bulldozes:
                raise InputError("--resume", "a checkpoint without a volume ledger", "one written by this terrasim "
                                 "version for a bulldozing run (delete the run's checkpoint.npz to start it again)")
            tables["ledger"] = np.zeros((self.worlds, D.LEDGER_COUNT))
        for name in HELD_TABLES:
            self._set(name, tables[name])
        self.state = TerrainState(**{name: self.backend.from_numpy(value) for name, value in checkpoint.state.items()})
        self._graphs.clear()  # they hold the arrays they were captured on
        self.records = types.SimpleNamespace(outputs=list(checkpoint.outputs), running=list(checkpoint.running),
                                             steps=list(checkpoint.steps), failed=dict(checkpoint.failed))
        self.frames = [list(frames) for frames in checkpoint.frames]
        self.status, self.reason = checkpoint.status.copy(), checkpoint.reason.copy()
        self.fallbacks, self.rounds = checkpoint.counters

    # --- results -------------------------------------------------------------------------------------------------
    def stop(self, status: str = "interrupted", reason: str = "stopped before the end of the run") -> None:
        """End every running world here."""
        for w in np.flatnonzero(self.status == ""):
            self.status[w], self.reason[w] = status, reason

    def results(self) -> list[TraverseResult]:
        """Each world's run, as a single traverse reports it."""
        seconds = time.perf_counter() - self._started
        final = self.state.to_numpy(self.backend)
        ledger = self._host("ledger").astype(float)
        out = []
        for w, scene in enumerate(self.scenes):
            state = {name: value[w] for name, value in final.items()}
            volume = bulldozing.VolumeLedger(*map(float, ledger[w]), enabled=scene.spec.bulldozing.enabled)
            volume.close(self.heights[w], state["height"], self.cell_size)
            frames = self.frames[w] or [(np.nan, np.nan, np.nan, state["height"])]
            times, rears, fronts, heights = zip(*frames)
            out.append(TraverseResult(
                timeseries=self.world_rows(w), frames_height=np.stack(heights), frames_time=np.array(times),
                frames_rear_x=np.array(rears), frames_front_x=np.array(fronts), final_state=state,
                height_initial=self.heights[w], soil_index=scene.soil_index, cell_size=self.cell_size,
                origin=(0.0, 0.0), status=self.status[w] or "interrupted", reason=self.reason[w],
                volume=volume.summary(), seconds=seconds,
                steps_per_second=sum(r[w] for r in self.records.running) / seconds if seconds > 0 else float("nan")))
        return out


HELD_TABLES = ("vehicle", "motion", "unknowns", "delta", "output", "ledger")  # what a checkpoint holds of the tables


@dataclasses.dataclass
class BatchCheckpoint:
    """A batch between two steps (host data): its tables, its terrains, what it has recorded."""

    step: int  # steps recorded
    tables: dict  # HELD_TABLES
    state: dict  # TerrainState arrays (worlds, ny, nx)
    outputs: np.ndarray  # (steps, worlds, OUTPUT_COUNT): every step's output rows
    running: np.ndarray  # (steps, worlds): which worlds each step recorded
    steps: np.ndarray  # (steps, worlds): the worlds' step numbers
    failed: dict  # (record, world) -> (status, reason)
    frames: list  # per world, its frames (time, rear x, front x, height)
    status: np.ndarray
    reason: np.ndarray
    counters: tuple  # (fallbacks, rounds)


def run_batch(scenes: list[Scene], backend, *, max_steps: int | None = None, frames_for=None, progress=None,
              should_stop=None, on_device: bool | None = None, resume: BatchCheckpoint | None = None,
              on_checkpoint=None, checkpoint_every: int = 25) -> list[TraverseResult]:
    """Drive every world to its end, each world's ``TraverseResult`` (SI, as ``run_traverse``'s):
    ``progress(step, count)`` after each step; ``should_stop()`` ends the run
    (status ``interrupted``); ``on_checkpoint(c)`` every ``checkpoint_every`` steps; ``resume`` goes on from one, to
    the result an uninterrupted run gives."""
    batch = BatchTraverse(scenes, backend, max_steps=max_steps, frames_for=frames_for, on_device=on_device)
    if resume is not None:
        batch.restore(resume)
    step = resume.step if resume is not None else 0
    while not batch.done:
        batch.step()
        if progress:
            progress(step, int(batch.counts.max()))
        step += 1
        if batch.done:
            break
        if should_stop and should_stop():
            batch.stop()
            break
        if on_checkpoint and step % checkpoint_every == 0:
            on_checkpoint(batch.checkpoint())
    return batch.results()


def run_batch_traverse(scene: Scene, backend, **options) -> TraverseResult:
    """``run_traverse`` of one scene as a batch of one (``run_batch``'s options)."""
    (result,) = run_batch([scene], backend, **options)
    return result


# --- the rows, and building the tables -------------------------------------------------------------------------------
def _travel_ratio(slip: float) -> float:
    return 1.0 - slip if slip >= 0.0 else 1.0 / (1.0 + slip)


def check_batch(scenes: list[Scene]) -> None:
    """Worlds that can step together: one grid, one sample count, memory mode, wheels whose windows stay apart.
    ``InputError`` naming the world and the field otherwise."""
    if not scenes:
        raise InputError("worlds", 0, "at least one world")
    first = scenes[0].spec
    for k, scene in enumerate(scenes):
        terrain, run = scene.spec.terrain, scene.spec.run
        grid = (terrain.cell_size, terrain.length, terrain.width)
        if grid != (first.terrain.cell_size, first.terrain.length, first.terrain.width):
            raise InputError(f"world {k}: terrain", grid, "the grid of the batch's first world (cell size, length, "
                             "width): run another grid as another batch")
        if run.samples != first.run.samples:
            raise InputError(f"world {k}: run.samples", run.samples, f"{first.run.samples}, the batch's")
        try:
            check_world(scene)
        except InputError as error:
            raise InputError(f"world {k}: {error.field}", error.value, error.accepted) from None


def check_world(scene: Scene) -> None:
    """What a world of a batch must be by itself: memory mode, wheels whose windows stay apart."""
    if scene.spec.drive.soil_mode != "memory":
        raise InputError("drive.soil_mode", scene.spec.drive.soil_mode,
                         "memory (a batched traverse runs both wheels on the world's grid)")
    vehicle, cell = scene.vehicle, scene.spec.terrain.cell_size
    clear = vehicle.front_wheel.radius + vehicle.rear_wheel.radius + 4.0 * cell
    if vehicle.wheelbase <= clear:
        raise InputError("vehicle.wheelbase", vehicle.wheelbase,
                         f"> {clear:g} m (the two wheels' windows must not overlap)")


def batchable(scene: Scene) -> bool:
    """Whether a scene's traverse can run as a batch (of one): memory mode, the wheels' windows apart."""
    try:
        check_batch([scene])
    except InputError:
        return False
    return True


def _soil_union(scenes) -> list:
    soils = []
    for scene in scenes:
        soils += [soil for soil in scene.soils if soil not in soils]
    return soils


def _union_index(scene: Scene, soils: list) -> np.ndarray:
    mapping = np.array([soils.index(soil) for soil in scene.soils], dtype=np.int32)
    return mapping[np.asarray(scene.soil_index, dtype=np.int64)]


def _step_count(scene: Scene, max_steps) -> int:
    step_length = scene.spec.run.step_length or scene.spec.terrain.cell_size
    count = int(np.ceil(scene.spec.run.distance / step_length - 1e-9))
    return count if max_steps is None else min(count, max_steps)


def _vehicle_row(scene: Scene, count: int) -> np.ndarray:
    vehicle, spec = scene.vehicle, scene.spec
    layout, options = Layout(spec.drive.layout), WheelOptions()
    values = {
        "weight": vehicle.weight, "wheelbase": vehicle.wheelbase, "cg_height": vehicle.cg_height,
        "pull_offset": vehicle.pull_offset, "eccentricity": vehicle.eccentricity, "pull_height": vehicle.pull_height,
        "wheels": vehicle.wheels_per_axle, "radius_front": vehicle.front_wheel.radius,
        "width_front": vehicle.front_wheel.width, "radius_rear": vehicle.rear_wheel.radius,
        "width_rear": vehicle.rear_wheel.width, "speed": vehicle.speed,
        "front_towed": 0.0 if layout.front_powered else 1.0, "rear_towed": 0.0 if layout.rear_powered else 1.0,
        "front_parallel_is_resistance": 1.0 if layout.value[0] == "R" else 0.0, "inclination_from_axles": 1.0,
        "slip_sinkage": 1.0 if options.slip_sinkage else 0.0, "track_y": 0.5 * spec.terrain.width,
        "start": default_start(scene), "step_length": spec.run.step_length or spec.terrain.cell_size,
        "braking": 1.0 if layout.braking else 0.0, "last_step": count,
        "stop_when_immobilised": 1.0 if spec.run.stop_when_immobilised else 0.0,
        "angle_code": FORCE_ANGLE_CODES[options.force_angle], "balance_code": BALANCE_CODES[options.vertical_balance],
    }
    cell, y = spec.terrain.cell_size, 0.5 * spec.terrain.width
    for end, wheel in (("front", vehicle.front_wheel), ("rear", vehicle.rear_wheel)):  # as GridWheel._window
        corner = max(int(np.floor((y - 0.5 * wheel.width) / cell)) - 1, 0)
        values[f"corner_y_{end}"], values[f"offset_y_{end}"] = corner, y - corner * cell
    return np.array([values[name] for name in B.VEHICLE_FIELDS], dtype=float)


def _bulldoze_row(scene: Scene) -> np.ndarray:
    rule = scene.spec.bulldozing
    values = {"enabled": 1.0 if rule.enabled else 0.0, "compaction_fraction": rule.compaction_fraction,
              "ahead_fraction": rule.ahead_fraction, "berm_width": rule.berm_width}
    return np.array([values[name] for name in D.BULLDOZE_FIELDS], dtype=float)


def _slip_schedule(scene: Scene, count: int) -> np.ndarray:
    step_length = scene.spec.run.step_length or scene.spec.terrain.cell_size
    return np.array([scene.spec.drive.slip_at(k * step_length) for k in range(count + 1)], dtype=float)


def _slope_profile(scene: Scene, model: TerrainModel) -> np.ndarray:
    return np.array([float(scene.spec.terrain.slope_at(x)) for x in model.cell_centres_x()], dtype=float)


def _window_cells(scenes, cell_size: float) -> tuple[int, int]:
    """The window of the batch's largest wheel (as ``GridWheel._window``), for every slot."""
    wheels = [w for scene in scenes for w in (scene.vehicle.front_wheel, scene.vehicle.rear_wheel)]
    return (max(int(np.ceil(w.width / cell_size)) + 3 for w in wheels),
            max(int(np.ceil(2.0 * w.radius / cell_size)) + 3 for w in wheels))


def _first_guess(scene: Scene, motion: np.ndarray) -> np.ndarray:
    """A world's unknowns to start its first Newton steps from: the static share of the weight (no pull),
    Bekker's sinkage of each wheel on its axle's soil and ground, a towed wheel at 3 % skid."""
    vehicle, spec = scene.vehicle, scene.spec
    slope, cell = motion[B.MOTION_SLOPE], spec.terrain.cell_size
    total = vehicle.weight * np.cos(slope)
    front_load = total * (0.5 - vehicle.eccentricity) - vehicle.weight * np.sin(slope) * vehicle.cg_height \
        / vehicle.wheelbase
    front_load = float(np.clip(front_load, 0.1 * total, 0.9 * total))
    j = int(np.clip(0.5 * spec.terrain.width / cell, 0, scene.heights.shape[0] - 1))
    values = [front_load]
    for x, wheel, load in ((motion[B.MOTION_FRONT_X], vehicle.front_wheel, front_load),
                           (motion[B.MOTION_REAR_X], vehicle.rear_wheel, total - front_load)):
        i = int(np.clip(x / cell, 0, scene.heights.shape[1] - 1))
        soil = scene.soils[int(scene.soil_index[j, i])]
        sinkage = float(bekker_sinkage_estimate(load / vehicle.wheels_per_axle, soil, wheel))
        values.append(float(scene.heights[j, i]) + wheel.radius - min(sinkage, 0.5 * wheel.radius))
    layout, slip = Layout(spec.drive.layout), spec.drive.slip_at(0.0)
    values += [_travel_ratio(slip) if layout.front_powered else 1.03,
               _travel_ratio(slip) if layout.rear_powered else 1.03]
    return np.array(values)


__all__ = ["BatchCheckpoint", "BatchTraverse", "batchable", "check_batch", "run_batch", "run_batch_traverse"]
