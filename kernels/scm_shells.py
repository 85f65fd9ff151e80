"""SCM's wheels stepping on a device, as Warp or Taichi kernels: the stages of ``physics/scm_rig_step`` (a wheel's
patch, its nodes, their sums; the single-wheel rig's body) and ``physics/scm_vehicle_step`` (a vehicle's wheel
centres, a towed wheel's spin, its body), a thin shell each, no host round trip within a step:

- the rig (``run_device_rig``): ``patch_rows``, ``patch``, ``nodes``, ``row_sums``, ``wheel_sums``, ``rig_body``;
- the vehicle (``DeviceVehicles``): ``centres``, ``patch_rows``, ``patch``, rounds of (``spin_rows``, ``spin_pick``)
  (the schedule's ``spin_candidates`` a round), ``nodes``, ``row_sums``, ``wheel_sums``, ``vehicle_body``.

Blocks of steps are captured once as a graph and replayed (``base.Graphs``): the step counts live on the device.
"""

import functools

import numpy as np

from terrasim.kernels.backends.base import Graphs
from terrasim.kernels.physics import scm_rig_step as R
from terrasim.kernels.physics import scm_vehicle_step as VS

ROW_FIELDS, RIG_FIELDS, WHEEL_COUNT = R.ROW_FIELDS, R.RIG_FIELDS, R.WHEEL_COUNT
WHEEL_X, WHEEL_Z, WHEEL_OMEGA = R.WHEEL_X, R.WHEEL_Z, R.WHEEL_OMEGA
NODE_STATE = ("level", "sinkage_plastic", "sigma_yield", "shear_displacement")  # the nodes' arrays, in order
BLOCK_STEPS = 50  # time steps a captured graph holds (a replay a block; progress between blocks)
STAGES = ("patch_rows", "patch", "nodes", "row_sums", "wheel_sums", "rig_body", "centres", "spin_rows", "spin_pick",
          "vehicle_body")


def _procedures(ops_key: int) -> dict:
    """The stages' procedures compiled for the backend's ``ops``, by name."""
    vehicle = VS.make_scm_vehicle_step(_OPS[ops_key])
    p = vehicle.shared
    return dict(patch_rows=p.patch_row, patch=p.patch, nodes=p.node, row_sums=p.row_sum, wheel_sums=p.wheel_sum,
                rig_body=p.body, centres=vehicle.centres, spin_rows=vehicle.spin_rows, spin_pick=vehicle.spin_pick,
                vehicle_body=vehicle.body)


@functools.cache
def warp_kernels(ops_key: int) -> dict:
    """The stages as Warp kernels, compiled once per ``ops``."""
    import warp as wp

    f = _procedures(ops_key)
    F1, F2, F3 = wp.array(dtype=wp.float32), wp.array2d(dtype=wp.float32), wp.array3d(dtype=wp.float32)
    patch_row, patch, node, row_sum, wheel_sum, rig_body = (f[name] for name in STAGES[:6])
    centres, spin_rows, spin_pick, vehicle_body = (f[name] for name in STAGES[6:])

    @wp.kernel(module="unique", enable_backward=False)
    def patch_rows_kernel(
        # Model
        rig: F1, ys: F1,
        # State in
        level_in: F3, wheel_in: F2,
        # Control
        wheels: int, window: int,
        # Out
        spans_out: F3,
    ):
        q, j = wp.tid()
        patch_row(q, j, wheels, rig, ys, level_in, wheel_in, window, spans_out)

    @wp.kernel(module="unique", enable_backward=False)
    def patch_kernel(
        # Model
        rig: F1, ys: F1,
        # In
        spans_in: F3,
        # State out
        wheel_out: F2,
    ):
        patch(wp.tid(), rig, ys, spans_in, wheel_out)

    @wp.kernel(module="unique", enable_backward=False)
    def nodes_kernel(
        # Model
        rig: F1, ys: F1,
        # State in
        level_in: F3, plastic_in: F3, yield_in: F3, shear_in: F3, wheel_in: F2,
        # Control
        wheels: int, window: int,
        # State out (the same arrays: a thread a node, in place)
        level_out: F3, plastic_out: F3, yield_out: F3, shear_out: F3,
        # Out
        force_out: F3,
    ):
        q, j, k = wp.tid()
        node(q, j, k, wheels, rig, ys, level_in, plastic_in, yield_in, shear_in, wheel_in, window, level_out,
             plastic_out, yield_out, shear_out, force_out)

    @wp.kernel(module="unique", enable_backward=False)
    def row_sums_kernel(
        # In
        force_in: F3,
        # Control
        window: int,
        # Out
        sums_out: F3,
    ):
        q, j = wp.tid()
        row_sum(q, j, force_in, window, sums_out)

    @wp.kernel(module="unique", enable_backward=False)
    def wheel_sums_kernel(
        # In
        sums_in: F3,
        # State out
        wheel_out: F2,
    ):
        wheel_sum(wp.tid(), sums_in, wheel_out)

    @wp.kernel(module="unique", enable_backward=False)
    def rig_body_kernel(
        # Model
        rig: F1,
        # State in
        wheel_in: F2,
        # State out (the same array: a thread a world, in place)
        wheel_out: F2,
        # Out
        rows_out: F3,
    ):
        rig_body(wp.tid(), rig, wheel_in, wheel_out, rows_out)

    @wp.kernel(module="unique", enable_backward=False)
    def centres_kernel(
        # Model
        vehicle: F2,
        # State in
        body_in: F2,
        # State out
        wheel_out: F2,
    ):
        centres(wp.tid(), vehicle, body_in, wheel_out)

    @wp.kernel(module="unique", enable_backward=False)
    def spin_rows_kernel(
        # Model
        vehicle: F2, rig: F1, ys: F1,
        # State in
        level_in: F3, plastic_in: F3, yield_in: F3, shear_in: F3, wheel_in: F2,
        # Control
        window: int,
        # Out
        moments_out: F3,
    ):
        q, c, j = wp.tid()
        spin_rows(q, c, j, vehicle, rig, ys, level_in, plastic_in, yield_in, shear_in, wheel_in, window, moments_out)

    @wp.kernel(module="unique", enable_backward=False)
    def spin_pick_kernel(
        # Model
        vehicle: F2,
        # In
        moments_in: F3,
        # State out
        wheel_out: F2,
    ):
        spin_pick(wp.tid(), vehicle, moments_in, wheel_out)

    @wp.kernel(module="unique", enable_backward=False)
    def vehicle_body_kernel(
        # Model
        vehicle: F2,
        # State in
        wheel_in: F2, body_in: F2, sums_in: F2,
        # State out (body and sums in place: a thread a world)
        body_out: F2, sums_out: F2,
        # Out
        rows_out: F3,
    ):
        vehicle_body(wp.tid(), vehicle, wheel_in, body_in, sums_in, body_out, sums_out, rows_out)

    kernels = (patch_rows_kernel, patch_kernel, nodes_kernel, row_sums_kernel, wheel_sums_kernel, rig_body_kernel,
               centres_kernel, spin_rows_kernel, spin_pick_kernel, vehicle_body_kernel)
    return dict(zip(STAGES, kernels))


def _ndarrays(ti) -> tuple:
    """Taichi's 1-, 2- and 3-D float32 ndarray types."""
    return tuple(ti.types.ndarray(dtype=ti.f32, ndim=n) for n in (1, 2, 3))


@functools.cache
def taichi_kernels(ops_key: int) -> dict:
    """The stages as Taichi kernels, built once per ``ops``."""
    import taichi as ti

    f, (F1, F2, F3) = _procedures(ops_key), _ndarrays(ti)
    patch_row, patch, node, row_sum, wheel_sum, rig_body = (f[name] for name in STAGES[:6])
    centres, spin_rows, spin_pick, vehicle_body = (f[name] for name in STAGES[6:])

    @ti.kernel
    def patch_rows_kernel(
        # Model
        rig: F1, ys: F1,
        # State in
        level_in: F3, wheel_in: F2,
        # Control
        wheels: ti.i32, window: ti.i32,
        # Out
        spans_out: F3,
    ):
        for q, j in ti.ndrange(spans_out.shape[0], spans_out.shape[1]):
            patch_row(q, j, wheels, rig, ys, level_in, wheel_in, window, spans_out)

    @ti.kernel
    def patch_kernel(
        # Model
        rig: F1, ys: F1,
        # In
        spans_in: F3,
        # State out
        wheel_out: F2,
    ):
        for q in range(spans_in.shape[0]):
            patch(q, rig, ys, spans_in, wheel_out)

    @ti.kernel
    def nodes_kernel(
        # Model
        rig: F1, ys: F1,
        # State in
        level_in: F3, plastic_in: F3, yield_in: F3, shear_in: F3, wheel_in: F2,
        # Control
        wheels: ti.i32, window: ti.i32,
        # State out (the same arrays: a thread a node, in place)
        level_out: F3, plastic_out: F3, yield_out: F3, shear_out: F3,
        # Out
        force_out: F3,
    ):
        for q, j, k in ti.ndrange(force_out.shape[0], level_in.shape[1], window):
            node(q, j, k, wheels, rig, ys, level_in, plastic_in, yield_in, shear_in, wheel_in, window, level_out,
                 plastic_out, yield_out, shear_out, force_out)

    @ti.kernel
    def row_sums_kernel(
        # In
        force_in: F3,
        # Control
        window: ti.i32,
        # Out
        sums_out: F3,
    ):
        for q, j in ti.ndrange(sums_out.shape[0], sums_out.shape[1]):
            row_sum(q, j, force_in, window, sums_out)

    @ti.kernel
    def wheel_sums_kernel(
        # In
        sums_in: F3,
        # State out
        wheel_out: F2,
    ):
        for q in range(sums_in.shape[0]):
            wheel_sum(q, sums_in, wheel_out)

    @ti.kernel
    def rig_body_kernel(
        # Model
        rig: F1,
        # State in
        wheel_in: F2,
        # State out (the same array: a thread a world, in place)
        wheel_out: F2,
        # Out
        rows_out: F3,
    ):
        for w in range(wheel_in.shape[0]):
            rig_body(w, rig, wheel_in, wheel_out, rows_out)

    @ti.kernel
    def centres_kernel(
        # Model
        vehicle: F2,
        # State in
        body_in: F2,
        # State out
        wheel_out: F2,
    ):
        for w in range(body_in.shape[0]):
            centres(w, vehicle, body_in, wheel_out)

    @ti.kernel
    def spin_rows_kernel(
        # Model
        vehicle: F2, rig: F1, ys: F1,
        # State in
        level_in: F3, plastic_in: F3, yield_in: F3, shear_in: F3, wheel_in: F2,
        # Control
        window: ti.i32,
        # Out
        moments_out: F3,
    ):
        for q, c, j in ti.ndrange(moments_out.shape[0], moments_out.shape[1], moments_out.shape[2]):
            spin_rows(q, c, j, vehicle, rig, ys, level_in, plastic_in, yield_in, shear_in, wheel_in, window,
                      moments_out)

    @ti.kernel
    def spin_pick_kernel(
        # Model
        vehicle: F2,
        # In
        moments_in: F3,
        # State out
        wheel_out: F2,
    ):
        for q in range(moments_in.shape[0]):
            spin_pick(q, vehicle, moments_in, wheel_out)

    @ti.kernel
    def vehicle_body_kernel(
        # Model
        vehicle: F2,
        # State in
        wheel_in: F2, body_in: F2, sums_in: F2,
        # State out (body and sums in place: a thread a world)
        body_out: F2, sums_out: F2,
        # Out
        rows_out: F3,
    ):
        for w in range(body_in.shape[0]):
            vehicle_body(w, vehicle, wheel_in, body_in, sums_in, body_out, sums_out, rows_out)

    kernels = (patch_rows_kernel, patch_kernel, nodes_kernel, row_sums_kernel, wheel_sums_kernel, rig_body_kernel,
               centres_kernel, spin_rows_kernel, spin_pick_kernel, vehicle_body_kernel)
    return dict(zip(STAGES, kernels))


_OPS = {}


def _stages(backend) -> dict:
    """The stages as calls ``stage(dim, *arguments)`` on ``backend`` (Warp: launches; Taichi: kernel calls)."""
    key = (backend.name, id(backend.ops))
    _OPS.setdefault(key, backend.ops)
    if backend.name == "warp":
        import warp as wp

        return {name: (lambda dim, *arguments, kernel=kernel: wp.launch(kernel, dim=dim, inputs=list(arguments),
                                                                      device=backend.device))
                for name, kernel in warp_kernels(key).items()}
    return {name: (lambda dim, *arguments, kernel=kernel: kernel(*arguments))
            for name, kernel in taichi_kernels(key).items()}


def _run_blocks(graphs: Graphs, one_step, steps: int, block_steps: int, progress=None) -> None:
    """``steps`` calls of ``one_step``: whole blocks of ``block_steps`` through ``graphs`` (the first launched and
    captured, the others its graph replayed; ``progress(done, steps)`` after each), the rest launched."""
    def block():
        for _ in range(block_steps):
            one_step()

    for k in range(steps // block_steps):
        graphs.launch(("block", block_steps), block)
        if progress is not None:
            progress((k + 1) * block_steps, steps)
    for _ in range(steps % block_steps):
        one_step()


def _node_state(backend, shape, level):
    """A world's nodes on the device: level (the initial terrain's, or level), plastic sinkage, yield pressure,
    shear displacement."""
    return [backend.zeros(shape) if level is None else backend.from_numpy(level),
            *(backend.zeros(shape) for _ in range(3))]


def run_device_rig(backend, rig_values: np.ndarray, ys: np.ndarray, shape: tuple[int, int, int], window: int,
                   wheel: np.ndarray, steps: int, progress=None, level: np.ndarray | None = None) -> np.ndarray:
    """``steps`` time steps of the worlds' rigs on ``backend``'s device (Warp or Taichi): the rows (steps, worlds,
    ``ROW_FIELDS``)."""
    s = _stages(backend)
    rig, ys_device, wheel_device = (backend.from_numpy(np.asarray(values, dtype=float))
                                    for values in (rig_values, ys, wheel))
    state = _node_state(backend, shape, level)
    worlds, rows_count = shape[0], shape[1]
    forces = backend.zeros((worlds, rows_count * window, R.FORCE_COUNT))
    spans, sums = backend.zeros((worlds, rows_count, 3)), backend.zeros((worlds, rows_count, R.FORCE_COUNT))
    rows = backend.zeros((steps, worlds, len(ROW_FIELDS)))

    def one_step():
        s["patch_rows"]((worlds, rows_count), rig, ys_device, state[0], wheel_device, 1, window, spans)
        s["patch"](worlds, rig, ys_device, spans, wheel_device)
        s["nodes"]((worlds, rows_count, window), rig, ys_device, *state, wheel_device, 1, window, *state, forces)
        s["row_sums"]((worlds, rows_count), forces, window, sums)
        s["wheel_sums"](worlds, sums, wheel_device)
        s["rig_body"](worlds, rig, wheel_device, wheel_device, rows)

    _run_blocks(Graphs(backend), one_step, steps, max(min(steps // 100, BLOCK_STEPS), 1), progress)
    return backend.to_numpy(rows)


class DeviceVehicles:
    """SCM's vehicles (a world each) on ``backend``'s device: their tables and node grids, stepped in blocks
    (``advance``); ``rows`` and ``sums`` read back each row's means and the running sums, ``state`` the nodes."""

    def __init__(self, backend, rig_values: np.ndarray, vehicle: np.ndarray, body: np.ndarray, wheel: np.ndarray,
                 ys: np.ndarray, level: np.ndarray, window: int, rows: int):
        self.backend, self.s, self.window = backend, _stages(backend), int(window)
        put = lambda values: backend.from_numpy(np.asarray(values, dtype=float))  # noqa: E731
        self.rig, self.vehicle, self.body, self.wheel, self.ys = (put(v) for v in (rig_values, vehicle, body, wheel,
                                                                                    ys))
        self.worlds, self.rows_count = level.shape[0], level.shape[1]
        self.state = _node_state(backend, level.shape, level)
        wheels = 2 * self.worlds
        self.forces = backend.zeros((wheels, self.rows_count * self.window, R.FORCE_COUNT))
        self.spans = backend.zeros((wheels, self.rows_count, 3))
        self.sums = backend.zeros((wheels, self.rows_count, R.FORCE_COUNT))
        # a towed wheel's spin: the schedule's candidates a round, rounds to 2^-16 of the bracket
        self.candidates = int(backend.schedule.spin_candidates)
        self.rounds = VS.spin_rounds(self.candidates)
        self.moments = backend.zeros((wheels, self.candidates, self.rows_count))
        self.row_sums = backend.zeros((self.worlds, len(VS.STEP_VALUES)))
        self.rows = backend.zeros((max(rows, 1), self.worlds, len(VS.STEP_VALUES)))
        self.graphs = Graphs(backend)
        self.steps = int(round(float(np.asarray(body)[0, VS.BODY_STEP])))  # the steps the body has taken
        self.row_every = int(round(float(np.asarray(vehicle)[0, VS.VEHICLE_FIELDS.index("row_every")])))

    def one_step(self) -> None:
        s, state, wheels, rows_count, window = self.s, self.state, 2 * self.worlds, self.rows_count, self.window
        s["centres"](self.worlds, self.vehicle, self.body, self.wheel)
        s["patch_rows"]((wheels, rows_count), self.rig, self.ys, state[0], self.wheel, 2, window, self.spans)
        s["patch"](wheels, self.rig, self.ys, self.spans, self.wheel)
        for _ in range(self.rounds):
            s["spin_rows"]((wheels, self.candidates, rows_count), self.vehicle, self.rig, self.ys, *state,
                           self.wheel, window, self.moments)
            s["spin_pick"](wheels, self.vehicle, self.moments, self.wheel)
        s["nodes"]((wheels, rows_count, window), self.rig, self.ys, *state, self.wheel, 2, window, *state,
                   self.forces)
        s["row_sums"]((wheels, rows_count), self.forces, window, self.sums)
        s["wheel_sums"](wheels, self.sums, self.wheel)
        s["vehicle_body"](self.worlds, self.vehicle, self.wheel, self.body, self.row_sums, self.body, self.row_sums,
                          self.rows)

    def advance(self, steps: int, block_steps: int) -> None:
        """``steps`` time steps, in captured blocks of ``block_steps``; never past what the rows table holds."""
        room = (self.rows.shape[0] + 1) * self.row_every - 1  # the step that would write past the last row
        if self.steps + steps > room:
            raise ValueError(f"{self.steps + steps} steps: the rows table holds {room} (rows of {self.row_every} "
                             "steps)")
        _run_blocks(self.graphs, self.one_step, steps, block_steps)
        self.steps += steps

    def read(self, state: bool = True) -> dict:
        """The tables (and the nodes' ``state``) as host arrays."""
        n = self.backend.to_numpy
        out = dict(body=n(self.body), rows=n(self.rows), row_sums=n(self.row_sums))
        if state:
            out["state"] = dict(zip(NODE_STATE, (n(a) for a in self.state)))
        return out

    def set_state(self, state: dict) -> None:
        """The nodes' state from host arrays (``NODE_STATE``'s names)."""
        for array, name in zip(self.state, NODE_STATE):
            self.backend.assign(array, np.asarray(state[name], dtype=float))


__all__ = ["run_device_rig", "DeviceVehicles", "ROW_FIELDS", "RIG_FIELDS", "WHEEL_COUNT", "STAGES"]
