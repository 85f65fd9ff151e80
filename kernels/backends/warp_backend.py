"""The NVIDIA Warp backend (the default): float32 arrays on ``cpu`` or ``cuda:N``; shells of a few lines each.

Reductions are block-level: each block of threads reduces its share of a world's window with ``tile_sum`` /
``tile_reduce`` and adds one value per block, not one atomic per cell (on the CPU a block is one thread looping over
its cells). A wheel solve can run entirely on the device (``WarpDeviceSolver``): a fixed number of bisection steps,
each a contact launch and a bracket update, captured once as a CUDA graph.
"""

import types

import numpy as np

from terrasim.errors import BackendUnavailableError
from terrasim.kernels import layout as L
from terrasim.kernels.backends.base import POINTWISE_LAWS, RESULTANT_FUNCTIONS, Backend, LaunchArguments
from terrasim.kernels.backends.base import reduction_start as _reduction_start

try:
    import warp as wp
except ImportError as error:  # pragma: no cover - warp-lang is a required dependency
    raise BackendUnavailableError(f"backend 'warp' is not installed ({error}); pip install warp-lang") from error

wp.config.log_level = wp.LOG_WARNING  # no start-up banner or module-load lines in the user's output

CELLS_PER_BLOCK = 2048  # window cells one block reduces (8 per thread at 256 threads)
BLOCK_DIM = 256
_INDEX = {name: L.CONTRIBUTION_FIELDS.index(name) for name in L.CONTRIBUTION_FIELDS}


@wp.func
def _real(index: int) -> float:
    return float(index)


OPS = types.SimpleNamespace(
    func=wp.func,
    where=wp.where,
    min=wp.min,
    max=wp.max,
    abs=wp.abs,
    sqrt=wp.sqrt,
    sin=wp.sin,
    cos=wp.cos,
    asin=wp.asin,
    acos=wp.acos,
    atan2=wp.atan2,
    exp=wp.exp,
    pow=wp.pow,
    real=_real,
    vector_type=lambda count: wp.types.vector(length=count, dtype=wp.float32),
    array2d_f=wp.array2d(dtype=wp.float32),
    array3d_f=wp.array3d(dtype=wp.float32),
    array2d_i=wp.array2d(dtype=wp.int32),
    array3d_i=wp.array3d(dtype=wp.int32),
)

F1 = wp.array(dtype=wp.float32)
F3 = wp.array3d(dtype=wp.float32)
I3 = wp.array3d(dtype=wp.int32)
F2 = wp.array2d(dtype=wp.float32)
I2 = wp.array2d(dtype=wp.int32)


class WarpBackend(Backend):
    name = "warp"

    def __init__(self, device: str = "cpu"):
        wp.init()
        if device.startswith("cuda") and not wp.is_cuda_available():
            raise BackendUnavailableError(f"backend 'warp' has no CUDA device here (asked for {device!r}); "
                                          "devices: " + ", ".join(str(d) for d in wp.get_devices()))
        try:
            self._device = wp.get_device(device)
        except (RuntimeError, ValueError) as error:
            raise BackendUnavailableError(f"backend 'warp': no device {device!r} ({error})") from error
        self.device = str(self._device)
        self.dtype = np.float32
        self.ops = OPS
        self._kernels = {}
        self.block_dim = BLOCK_DIM if self._device.is_cuda else 1

    @property
    def device_solver(self):
        return WarpDeviceSolver

    def device_name(self) -> str:
        return self._device.name

    def from_numpy(self, array, integer=False):
        return wp.array(np.ascontiguousarray(array, dtype=np.int32 if integer else np.float32), device=self._device)

    def to_numpy(self, array):
        return array.numpy()

    def assign(self, array, values):
        array.assign(np.ascontiguousarray(values, dtype=np.int32 if array.dtype == wp.int32 else np.float32))

    def synchronize(self):
        wp.synchronize_device(self._device)

    def kernels(self, samples: int):
        """The shells for ``samples`` sub-cells, built once: contact, rut, fused contact + rut, bisection step."""
        if samples in self._kernels:
            return self._kernels[samples]
        cell_contact, cell_leave_rut = self.bodies(samples)
        resultants = self.resultants
        sums, count = L.SUM_COUNT, L.CONTRIBUTION_COUNT
        Contribution = OPS.vector_type(count)
        vertical, moment, horizontal = _INDEX["normal_vertical"], _INDEX["normal_moment"], _INDEX["normal_horizontal"]
        torque, shear_vertical, entry_surface = _INDEX["torque"], _INDEX["shear_vertical"], _INDEX["entry_surface"]

        @wp.func
        def reduce_block(acc: Contribution, w: int, lane: int, out: F2):
            tile = wp.tile(acc)
            total = wp.tile_sum(tile, axis=1)
            most = wp.tile_reduce(wp.max, tile, axis=1)
            if lane == 0:
                for q in range(sums):
                    wp.atomic_add(out, w, q, total[q])
                for q in range(sums, count):
                    wp.atomic_max(out, w, q, most[q])

        @wp.func
        def start() -> Contribution:
            acc = Contribution()
            for q in range(sums, count):
                acc[q] = L.NO_SURFACE
            return acc

        @wp.func
        def combine(acc: Contribution, c: Contribution) -> Contribution:
            for q in range(sums):
                acc[q] = acc[q] + c[q]
            for q in range(sums, count):
                acc[q] = wp.max(acc[q], c[q])
            return acc

        @wp.kernel(module="unique", enable_backward=False)
        def contact_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                           sinkage_max: F3, displaced: F3, wheel: F2, window: I2, count_y: int, count_x: int,
                           out: F2):
            w, block, lane = wp.tid()
            first = block * CELLS_PER_BLOCK
            last = wp.min(first + CELLS_PER_BLOCK, count_y * count_x)
            acc = start()
            for k in range(first + lane, last, wp.block_dim()):
                c = cell_contact(w, k // count_x, k % count_x, cell_size, height_initial, soil_index, soil_table,
                                 height, sinkage_max, displaced, wheel, window)
                acc = combine(acc, c)
            reduce_block(acc, w, lane, out)

        @wp.kernel(module="unique", enable_backward=False)
        def rut_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                       sinkage_max: F3, pressure_max: F3, recovery: F3, displaced: F3, wheel: F2, window: I2,
                       height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3,
                       displaced_out: F3):
            w, jj, ii = wp.tid()
            cell_leave_rut(w, jj, ii, cell_size, height_initial, soil_index, soil_table, height, sinkage_max,
                           pressure_max, recovery, displaced, wheel, window, height_out, sinkage_max_out,
                           pressure_max_out, recovery_out, displaced_out)

        @wp.kernel(module="unique", enable_backward=False)
        def fused_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                         sinkage_max: F3, pressure_max: F3, recovery: F3, displaced: F3, wheel: F2, window: I2,
                         count_y: int, count_x: int, out: F2, height_out: F3, sinkage_max_out: F3,
                         pressure_max_out: F3, recovery_out: F3, displaced_out: F3):
            # Stress evaluation, reduction and soil update in one pass over the cells.
            w, block, lane = wp.tid()
            first = block * CELLS_PER_BLOCK
            last = wp.min(first + CELLS_PER_BLOCK, count_y * count_x)
            acc = start()
            for k in range(first + lane, last, wp.block_dim()):
                jj, ii = k // count_x, k % count_x
                c = cell_contact(w, jj, ii, cell_size, height_initial, soil_index, soil_table, height, sinkage_max,
                                 displaced, wheel, window)
                acc = combine(acc, c)
                cell_leave_rut(w, jj, ii, cell_size, height_initial, soil_index, soil_table, height, sinkage_max,
                               pressure_max, recovery, displaced, wheel, window, height_out, sinkage_max_out,
                               pressure_max_out, recovery_out, displaced_out)
            reduce_block(acc, w, lane, out)

        @wp.kernel(module="unique", enable_backward=False)
        def bisect_kernel(out: F2, wheel: F2, load: F1, low: F1, high: F1, angle_code: int, balance_code: int):
            # One bisection step per world on its own reduced contributions; resets the reduction for the next.
            w = wp.tid()
            axle = wheel[w, L.WHEEL_AXLE_HEIGHT]
            radius = wheel[w, L.WHEEL_RADIUS]
            entry = resultants.entry_angle(out[w, entry_surface], axle, radius)
            angle = resultants.force_angle(angle_code, out[w, vertical], out[w, moment], out[w, horizontal], entry)
            residual = resultants.vertical_residual(balance_code, out[w, vertical], out[w, shear_vertical],
                                                    out[w, torque] / radius, angle, load[w])
            if residual > 0.0:  # the soil carries more than the load: the axle rises
                low[w] = axle
            else:
                high[w] = axle
            wheel[w, L.WHEEL_AXLE_HEIGHT] = 0.5 * (low[w] + high[w])
            for q in range(sums):
                out[w, q] = 0.0
            for q in range(sums, count):
                out[w, q] = L.NO_SURFACE

        self._kernels[samples] = types.SimpleNamespace(contact=contact_kernel, rut=rut_kernel, fused=fused_kernel,
                                                       bisect=bisect_kernel)
        return self._kernels[samples]

    def _blocks(self, a: LaunchArguments) -> int:
        return -(-a.window_shape[1] * a.window_shape[2] // CELLS_PER_BLOCK)

    def _state_inputs(self, a: LaunchArguments, *, rut: bool):
        head = [float(a.cell_size), a.height_initial, a.soil_index, a.soil_table, a.height, a.sinkage_max]
        return head + ([a.pressure_max, a.recovery] if rut else []) + [a.displaced, a.wheel, a.window]

    def launch_contact(self, a: LaunchArguments, samples: int, out) -> None:
        wp.launch_tiled(self.kernels(samples).contact, dim=(a.window_shape[0], self._blocks(a)), device=self._device,
                        inputs=self._state_inputs(a, rut=False) + [a.window_shape[1], a.window_shape[2]],
                        outputs=[out], block_dim=self.block_dim)

    def contact(self, arguments: LaunchArguments, samples: int) -> np.ndarray:
        out = self.from_numpy(_reduction_start(arguments.window_shape[0]))
        self.launch_contact(arguments, samples, out)
        return out.numpy().astype(float)

    def leave_rut(self, arguments: LaunchArguments, out: LaunchArguments, samples: int) -> None:
        wp.launch(self.kernels(samples).rut, dim=arguments.window_shape, device=self._device,
                  inputs=self._state_inputs(arguments, rut=True),
                  outputs=[out.height, out.sinkage_max, out.pressure_max, out.recovery, out.displaced])

    def contact_and_leave_rut(self, arguments: LaunchArguments, out: LaunchArguments, samples: int) -> np.ndarray:
        sums = self.from_numpy(_reduction_start(arguments.window_shape[0]))
        self.launch_fused(arguments, out, samples, sums)
        return sums.numpy().astype(float)

    def launch_fused(self, a: LaunchArguments, out: LaunchArguments, samples: int, sums) -> None:
        wp.launch_tiled(self.kernels(samples).fused, dim=(a.window_shape[0], self._blocks(a)), device=self._device,
                        inputs=self._state_inputs(a, rut=True) + [a.window_shape[1], a.window_shape[2]],
                        outputs=[sums, out.height, out.sinkage_max, out.pressure_max, out.recovery, out.displaced],
                        block_dim=self.block_dim)

    # --- gradients (Warp's tape) ---------------------------------------------------------------------------------
    def _gradient_kernels(self, samples: int):
        key = ("gradient", samples)
        if key not in self._kernels:
            cell_contact, _ = self.bodies(samples)
            sums, top = L.SUM_COUNT, _INDEX["pressure_max"]

            @wp.func
            def at_top(value: float, top_value: float) -> float:
                # 1 for a cell that carries the window's largest pressure (to float32 rounding), else 0
                return wp.where(top_value > 0.0, wp.where(value >= top_value * (1.0 - 1e-6), 1.0, 0.0), 0.0)

            @wp.kernel(module="unique", enable_backward=False)
            def tie_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                           sinkage_max: F3, displaced: F3, wheel: F2, window: I2, count_x: int, top_value: F1,
                           ties: F1):
                w, k = wp.tid()
                c = cell_contact(w, k // count_x, k % count_x, cell_size, height_initial, soil_index, soil_table,
                                 height, sinkage_max, displaced, wheel, window)
                wp.atomic_add(ties, w, at_top(c[top], top_value[w]))

            @wp.kernel(module="unique")
            def gradient_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                                sinkage_max: F3, displaced: F3, wheel: F2, window: I2, count_x: int, top_value: F1,
                                ties: F1, out: F2):
                # One thread per cell, plain atomic sums: differentiable by the tape. The largest pressure enters
                # as the mean of the cells that carry it, so its adjoint flows to them (the max itself has none).
                w, k = wp.tid()
                c = cell_contact(w, k // count_x, k % count_x, cell_size, height_initial, soil_index, soil_table,
                                 height, sinkage_max, displaced, wheel, window)
                for q in range(sums):
                    wp.atomic_add(out, w, q, c[q])
                wp.atomic_add(out, w, sums, at_top(c[top], top_value[w]) * c[top] / wp.max(ties[w], 1.0))

            self._kernels[key] = (tie_kernel, gradient_kernel)
        return self._kernels[key]

    def contact_jacobian(self, a: LaunchArguments, samples: int, pressure_max: np.ndarray):
        """d(resultant)/d(wheel table column) and d(resultant)/d(soil constant) per world, by the tape.

        Resultants: the sums of ``layout.SUM_FIELDS`` and then the largest pressure (``pressure_max``, the forward
        pass's maxima). Returns (wheel (worlds, SUM_COUNT + 1, WHEEL_COLUMNS), soil (worlds, SUM_COUNT + 1, soils,
        SOIL_COLUMNS)), float64.
        """
        tie_kernel, gradient_kernel = self._gradient_kernels(samples)
        worlds, ny, nx = a.window_shape
        fields = L.SUM_COUNT + 1
        device = self._device
        wheel = wp.array(a.wheel.numpy(), dtype=wp.float32, device=device, requires_grad=True)
        table = a.soil_table.numpy()
        soil = wp.array(np.ascontiguousarray(np.broadcast_to(table, (worlds, *table.shape[1:]))), dtype=wp.float32,
                        device=device, requires_grad=True)  # one copy per world: per-world gradients
        top = self.from_numpy(np.asarray(pressure_max, dtype=np.float32))
        ties = wp.zeros(worlds, dtype=wp.float32, device=device)
        head = [float(a.cell_size), a.height_initial, a.soil_index]
        tail = [a.height, a.sinkage_max, a.displaced]
        wp.launch(tie_kernel, dim=(worlds, ny * nx), device=device,
                  inputs=head + [soil] + tail + [wheel, a.window, nx, top], outputs=[ties])
        out = wp.zeros((worlds, fields), dtype=wp.float32, device=device, requires_grad=True)
        tape = wp.Tape()
        with tape:
            wp.launch(gradient_kernel, dim=(worlds, ny * nx), device=device,
                      inputs=head + [soil] + tail + [wheel, a.window, nx, top, ties], outputs=[out])
        wheel_grads = np.zeros((worlds, fields, L.WHEEL_COLUMNS))
        soil_grads = np.zeros((worlds, fields, *table.shape[1:]))
        for q in range(fields):
            seed = np.zeros((worlds, fields), dtype=np.float32)
            seed[:, q] = 1.0
            tape.backward(grads={out: wp.array(seed, device=device)})
            wheel_grads[:, q] = wheel.grad.numpy()
            soil_grads[:, q] = soil.grad.numpy()
            tape.zero()
        return wheel_grads, soil_grads

    def pointwise(self, law, *arrays):
        if len(arrays) != POINTWISE_LAWS[law]:
            raise ValueError(f"{law} takes {POINTWISE_LAWS[law]} arrays")
        if law in RESULTANT_FUNCTIONS:
            return _resultant_map(self, law, arrays)
        inputs = [self.from_numpy(np.asarray(a, dtype=np.float32).reshape(-1)) for a in arrays]
        result = wp.map(getattr(self.laws, law), *inputs, device=self._device)
        return result.numpy().astype(float).reshape(np.shape(arrays[0]))


def _resultant_map(backend: WarpBackend, law: str, arrays):
    """The wheel-level relations elementwise (their reading codes arrive as floats, cast to int here)."""
    key = ("resultants", law)
    if key not in backend._kernels:
        functions = backend.resultants

        @wp.kernel(module="unique", enable_backward=False)
        def entry_kernel(a: F1, b: F1, c: F1, out: F1):
            k = wp.tid()
            out[k] = functions.entry_angle(a[k], b[k], c[k])

        @wp.kernel(module="unique", enable_backward=False)
        def angle_kernel(code: F1, a: F1, b: F1, c: F1, d: F1, out: F1):
            k = wp.tid()
            out[k] = functions.force_angle(int(code[k]), a[k], b[k], c[k], d[k])

        @wp.kernel(module="unique", enable_backward=False)
        def balance_kernel(code: F1, a: F1, b: F1, c: F1, d: F1, e: F1, out: F1):
            k = wp.tid()
            out[k] = functions.vertical_residual(int(code[k]), a[k], b[k], c[k], d[k], e[k])

        backend._kernels[("resultants", "entry_angle")] = entry_kernel
        backend._kernels[("resultants", "force_angle")] = angle_kernel
        backend._kernels[("resultants", "vertical_residual")] = balance_kernel
    inputs = [backend.from_numpy(np.asarray(a, dtype=np.float32).reshape(-1)) for a in arrays]
    out = wp.zeros(inputs[0].shape, dtype=wp.float32, device=backend._device)
    wp.launch(backend._kernels[key], dim=inputs[0].shape, inputs=inputs, outputs=[out], device=backend._device)
    return out.numpy().astype(float).reshape(np.shape(arrays[0]))


class WarpDeviceSolver:
    """The axle heights at which each world's vertical balance holds, solved on the device: ``steps`` bisections,
    each one contact launch and one bracket update, captured once as a CUDA graph (a plain launch loop on the CPU).
    Arrays are kept between solves; ``solve`` copies the loads and brackets in, runs, and copies the result out."""

    def __init__(self, backend: WarpBackend, arguments: LaunchArguments, samples: int, angle_code: int,
                 balance_code: int, steps: int = 26):
        self.backend, self.arguments, self.samples = backend, arguments, samples
        self.codes, self.steps = (angle_code, balance_code), steps
        worlds = arguments.window_shape[0]
        self.load = backend.zeros(worlds)
        self.low, self.high = backend.zeros(worlds), backend.zeros(worlds)
        self.out = backend.from_numpy(_reduction_start(worlds))

    def _run(self, steps: int):
        kernels = self.backend.kernels(self.samples)
        worlds = self.arguments.window_shape[0]
        for _ in range(steps):
            self.backend.launch_contact(self.arguments, self.samples, self.out)
            wp.launch(kernels.bisect, dim=worlds, device=self.backend._device,
                      inputs=[self.out, self.arguments.wheel, self.load, self.low, self.high, *self.codes])
        self.backend.launch_contact(self.arguments, self.samples, self.out)  # the resultants at the answer

    def solve(self, load: np.ndarray, low: np.ndarray, high: np.ndarray, table: np.ndarray, steps: int | None = None):
        """(axle heights, their resultants) after ``steps`` bisections of [low, high]."""
        steps = self.steps if steps is None else steps
        backend = self.backend

        def upload():
            backend.assign(self.load, load)
            backend.assign(self.low, low)
            backend.assign(self.high, high)
            start = table.copy()
            start[:, L.WHEEL_AXLE_HEIGHT] = 0.5 * (low + high)
            backend.assign(self.arguments.wheel, start)
            backend.assign(self.out, _reduction_start(len(load)))

        upload()
        device = backend._device
        if device.is_cuda:
            graphs = self.__dict__.setdefault("graphs", {})
            if steps not in graphs:
                self._run(steps)  # loads the modules (capture cannot) and warms up
                upload()
                wp.capture_begin(device)
                try:
                    self._run(steps)
                finally:
                    graphs[steps] = wp.capture_end(device)
            wp.capture_launch(graphs[steps])
        else:
            self._run(steps)
        axle = 0.5 * (self.low.numpy().astype(float) + self.high.numpy().astype(float))
        return axle, self.out.numpy().astype(float)
