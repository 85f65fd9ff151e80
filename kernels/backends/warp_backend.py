"""The NVIDIA Warp backend (the default): float32 arrays on ``cpu`` or ``cuda:N``, the launches of ``warp_kernels``.

Reductions are warp-level: each warp of a block reduces its share of a world's window by shuffles and writes one
value per warp, folded in a fixed order by a second launch (no atomics: the same solve gives the same bits). On the
CPU a block is one thread looping over its cells; on CUDA a small problem takes small shares, so that it still
spreads over the SMs. How the launches are laid out is the backend's ``WarpSchedule``. A wheel solve runs entirely on
the device (``WarpDeviceSolver``, multisection), captured once as a CUDA graph.
"""

import collections
import functools
import math

import numpy as np

from terrasim.errors import BackendUnavailableError
from terrasim.kernels import layout as L
from terrasim.kernels.backends.base import Backend, Graphs, WheelBatch
from terrasim.kernels.backends.multisection import DeviceSolver
from terrasim.kernels.backends.warp_device import BOX_EMPTY, OPS, WALK_CODES, wp
from terrasim.kernels.backends.warp_kernels import cell_kernels, gradient_kernels, section_kernel
from terrasim.kernels.schedule import WARP_LANES, WarpSchedule

# A small problem (one wheel: ~4000 cells) is spread to about this many blocks per SM, down to one cell per thread,
# instead of 2048 cells a block on two SMs; a large batch fills the GPU with whole blocks either way.
BLOCKS_PER_SM = 8


def block_shares(worlds: int, cells: int, block_dim: int, most: int, sm_count: int | None) -> tuple[int, int]:
    """(window cells per block, blocks per world) for ``worlds`` windows of ``cells`` cells: up to ``most`` cells a
    block of ``block_dim`` threads, fewer (down to one per thread) where the worlds alone would leave a GPU of
    ``sm_count`` SMs idle. On the CPU (``sm_count`` None) a block is one thread: the largest share. An empty batch
    (no world) gets the GPU's share of one world: its launch has no thread and is skipped."""
    cells_per_block = most
    if sm_count is not None:
        blocks_per_world = -(-BLOCKS_PER_SM * sm_count // max(worlds, 1))
        cells_per_block = min(max(-(-cells // blocks_per_world), block_dim), most)
    return cells_per_block, -(-cells // cells_per_block)


class WarpBackend(Backend):
    name = "warp"

    def __init__(self, device: str = "cpu", schedule: WarpSchedule | None = None):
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
        self._launches = collections.OrderedDict()  # recorded launches, the latest last (``_launch``)
        self._partials = {}  # (worlds, slots) -> the per-warp shares of a reduction
        self._sums = {}  # worlds -> the resultants of a call waited on at once (``_sums_for``)
        self.schedule = WarpSchedule.default_for(self.device) if schedule is None else schedule
        self.schedule.check_device(self.device)
        self._boxes = {}  # worlds -> the split fused pass's boxes (``_boxes_for``)

    @property
    def device_solver(self):
        return WarpDeviceSolver

    def device_name(self) -> str:
        return self._device.name

    def device_memory(self) -> float | None:
        return float(self._device.total_memory) if self._device.is_cuda else None

    def from_numpy(self, array, integer=False):
        return wp.array(np.ascontiguousarray(array, dtype=np.int32 if integer else np.float32), device=self._device)

    def to_numpy(self, array):
        return array.numpy()

    def assign(self, array, values):
        array.assign(np.ascontiguousarray(values, dtype=np.int32 if array.dtype == wp.int32 else np.float32))

    def world_copy(self, array, w, integer=False):  # on the device: no trip of the whole batch through the host
        return wp.clone(array[w : w + 1])

    def synchronize(self):
        wp.synchronize_device(self._device)

    def capture(self, launches):
        if not self.schedule.capture_graphs:
            return None
        with wp.ScopedCapture(device=self._device, force_module_load=False) as captured:  # loaded by the run before
            launches()
        return captured.graph

    def replay(self, graph):
        wp.capture_launch(graph)

    def kernels(self, samples: int):
        """The shells for ``samples`` sub-cells under this backend's schedule (``cell_kernels``)."""
        return cell_kernels(self.schedule, samples)

    def section_kernel(self, candidates: int):
        """One multisection round per world, ``candidates`` heights a world (``warp_kernels.section_kernel``)."""
        return section_kernel(self.schedule, candidates)

    def _blocks(self, wheels: WheelBatch, block_dim: int, most: int) -> tuple[int, int]:
        """``block_shares`` of this launch's windows on this device."""
        worlds, count_y, count_x = wheels.shape
        sm_count = self._device.sm_count if self._device.is_cuda else None
        return block_shares(worlds, count_y * count_x, block_dim, most, sm_count)

    def _reduced_launch(self, kernels, kernel, wheels: WheelBatch, inputs, sums, threads: str, most: int,
                        walk: str | None = None, outputs=(), boxes=None) -> None:
        """A block-reduced launch over each world's window: (worlds, blocks per world) blocks of
        ``block_dim_<threads>`` threads sharing at most ``most`` cells, each warp's share into a slot of its own
        (block-major, warp-minor), then folded into ``sums`` in slot order, the fold emptying ``boxes`` where given.
        The kernel takes ``inputs``, then (where ``walk`` names its walk, ``walk_<walk>``) the window and its share,
        then ``outputs`` and the shares."""
        worlds, count_y, count_x = wheels.shape
        block_dim = getattr(self.schedule, f"block_dim_{threads}")
        cells_per_block, blocks = self._blocks(wheels, block_dim, most)
        slots = blocks * max(block_dim // WARP_LANES, 1)  # a slot a warp (``reduce_block``, ``warps_per_block``)
        partial = self._partials.get((worlds, slots))
        if partial is None:  # kept: a captured graph reuses it, and allocation cannot happen inside a capture
            partial = self._partials[(worlds, slots)] = wp.zeros((worlds, slots, L.CONTRIBUTION_COUNT),
                                                                 dtype=wp.float32, device=self._device)
        walked = [] if walk is None else [count_y, count_x, cells_per_block,
                                          WALK_CODES[getattr(self.schedule, f"walk_{walk}")]]
        self._launch(kernel, (worlds, blocks), [*inputs, *walked, *outputs, partial], block_dim=block_dim)
        empty = boxes is not None
        self._launch(kernels.finish, (worlds, L.CONTRIBUTION_COUNT),
                     [partial, int(empty), sums, boxes if empty else self._boxes_for(1)])

    def _launch(self, kernel, dim: tuple, arguments: list, *, block_dim: int | None = None) -> None:
        """``wp.launch`` of ``kernel`` (``wp.launch_tiled`` where ``block_dim`` is given) on the device's stream,
        replayed from a recorded launch where one of the same kernel, shape and arguments was recorded
        (the schedule's ``launch_cache``; 0: a plain launch each time)."""
        options = {"dim": dim, "inputs": arguments, "device": self._device}
        launcher = wp.launch if block_dim is None else functools.partial(wp.launch_tiled, block_dim=block_dim)
        kept = self.schedule.launch_cache
        arguments_key = _arguments_key(arguments) if kept else None
        if arguments_key is None:  # nothing kept, or an argument the key cannot stand for
            launcher(kernel, **options)
            return
        key = (kernel, dim, block_dim, arguments_key)
        launch = self._launches.get(key)
        if launch is None:
            launch = launcher(kernel, **options, record_cmd=True)
            # (None: a launch of no thread, which Warp skips; a deterministic-mode launch needs its arguments)
            if type(launch) is not wp.Launch:
                if launch is not None:
                    launch.launch()
                return
            # Kept without its arguments (a plain launch keeps them only for Warp's APIC capture, and takes None):
            # the key is all that the launch packed, so it stands for any arrays of that key, and holds none alive.
            launch.fwd_args = None
            self._launches[key] = launch
            while len(self._launches) > kept:  # the least recently used first
                self._launches.popitem(last=False)
        else:
            self._launches.move_to_end(key)
        launch.launch()

    # --- the launches: (model, state, wheels) -------------------------------------------------------------------
    def launch_contact(self, model, state, wheels: WheelBatch, sums_out) -> None:
        """The stress evaluation of every window cell, its resultants folded into the device array ``sums_out``."""
        kernels = self.kernels(wheels.samples)
        self._reduced_launch(kernels, kernels.contact, wheels, [*_model(model), *_state(state), wheels.table,
                                                                wheels.window], sums_out, "contact",
                             self.schedule.cells_per_block, walk="contact")

    def contact(self, model, state, wheels: WheelBatch) -> np.ndarray:
        sums = self._sums_for(wheels.worlds)
        self.launch_contact(model, state, wheels, sums)
        return sums.numpy().astype(float)

    def _sums_for(self, worlds: int):
        """The worlds' resultants for a call that copies them to the host at once (``contact``), kept between calls
        as the partials, so the fold's launch repeats and replays. Never initialised: the fold (``finish_kernel``)
        writes every entry, its start values (``reduction_start``) included, so there is nothing to upload."""
        if worlds not in self._sums:
            self._sums[worlds] = wp.empty((worlds, L.CONTRIBUTION_COUNT), dtype=wp.float32, device=self._device)
        return self._sums[worlds]

    def leave_rut(self, model, state_in, state_out, wheels: WheelBatch) -> None:
        self._launch_rut(self.kernels(wheels.samples).rut, model, state_in, state_out, wheels, self._boxes_for(1),
                         "rut")

    def _launch_rut(self, kernel, model, state_in, state_out, wheels: WheelBatch, boxes, threads: str) -> None:
        """The soil update (``rut``, or the split's ``bounding_rut`` growing ``boxes``) in blocks of
        ``block_dim_<threads>`` threads."""
        worlds, count_y, count_x = wheels.shape
        block_dim = getattr(self.schedule, f"block_dim_{threads}")
        cells_per_block, blocks = self._blocks(wheels, block_dim, self.schedule.cells_per_block_rut)
        self._launch(kernel, (worlds, blocks), [*_model(model), *_state(state_in, rut=True), wheels.table,
                                                wheels.window, count_y, count_x, cells_per_block,
                                                *_state(state_out, rut=True), boxes], block_dim=block_dim)

    def _boxes_for(self, worlds: int):
        """The split fused pass's boxes, one row of four bounds a world (``box_with``), kept between launches as
        the partials, and empty (``BOX_EMPTY``) between passes: each split pass empties them after its last read.
        The plain soil update takes one it never touches."""
        if worlds not in self._boxes:
            boxes = self._boxes[worlds] = wp.empty((worlds, 4), dtype=wp.int32, device=self._device)
            boxes.fill_(BOX_EMPTY)
        return self._boxes[worlds]

    def contact_and_leave_rut(self, model, state_in, state_out, wheels: WheelBatch) -> np.ndarray:
        sums = self._sums_for(wheels.worlds)
        self.launch_fused(model, state_in, state_out, wheels, sums)
        return sums.numpy().astype(float)

    def launch_fused(self, model, state_in, state_out, wheels: WheelBatch, sums_out) -> None:
        """The stress evaluation and the soil update in one pass (split by the guard where ``split_fused`` says)."""
        kernels = self.kernels(wheels.samples)
        if _writes_what_it_reads(model, state_in, state_out):
            # An update in place: the stress evaluation first, then the soil update, which reads only the cell it
            # writes (the band walk reads the axle's column once per thread, which another block may have written
            # by then, and the split's second launch would read the state its first one wrote)
            self.launch_contact(model, state_in, wheels, sums_out)
            self.leave_rut(model, state_in, state_out, wheels)
        elif self.schedule.splits(math.prod(wheels.shape)):
            self._launch_split(kernels, model, state_in, state_out, wheels, sums_out)
        else:
            self._reduced_launch(kernels, kernels.fused, wheels, [*_model(model), *_state(state_in, rut=True),
                                                                  wheels.table, wheels.window], sums_out, "fused",
                                 self.schedule.cells_per_block, walk="fused", outputs=_state(state_out, rut=True))

    def _launch_split(self, kernels, model, state_in, state_out, wheels: WheelBatch, sums_out) -> None:
        """The split fused pass: the soil update, which bounds each world's boxes, then the stress evaluation of the
        boxes' cells, then the fold, which empties the boxes behind the launches (ahead of them the device would sit
        idle for the next launch's host latency; a pass cut short leaves a box too large, never too small, as the
        bounds grow by minima, so it stays correct)."""
        boxes = self._boxes_for(wheels.worlds)
        self._launch_rut(kernels.bounding_rut, model, state_in, state_out, wheels, boxes, "split")
        self._reduced_launch(kernels, kernels.boxed, wheels, [*_model(model), *_state(state_in), boxes, wheels.table,
                                                              wheels.window], sums_out, "split",
                             self.schedule.cells_per_block_boxed, boxes=boxes)

    # --- gradients (Warp's tape) ---------------------------------------------------------------------------------
    def contact_jacobian(self, model, state, wheels: WheelBatch, pressure_max: np.ndarray):
        """d(resultant)/d(wheel table column) and d(resultant)/d(soil constant) per world, by the tape.

        Resultants: the sums of ``layout.SUM_FIELDS`` and then the largest pressure (``pressure_max``, the forward
        pass's maxima). Returns (wheel (worlds, SUM_COUNT + 1, WHEEL_COLUMNS), soil (worlds, SUM_COUNT + 1, soils,
        SOIL_COLUMNS)), float64.
        """
        tie_kernel, gradient_kernel = gradient_kernels(wheels.samples)
        worlds, ny, nx = wheels.shape
        fields = L.SUM_COUNT + 1
        device = self._device
        wheel = wp.array(wheels.table.numpy(), dtype=wp.float32, device=device, requires_grad=True)
        table = model.soil_table.numpy()
        soil = wp.array(np.ascontiguousarray(np.broadcast_to(table, (worlds, *table.shape[1:]))), dtype=wp.float32,
                        device=device, requires_grad=True)  # one copy per world: per-world gradients
        top = self.from_numpy(np.asarray(pressure_max, dtype=np.float32))
        ties = wp.zeros(worlds, dtype=wp.float32, device=device)
        model_state = [float(model.cell_size), model.height_initial, model.soil_index, soil, *_state(state)]
        wp.launch(tie_kernel, dim=(worlds, ny * nx), device=device,
                  inputs=[*model_state, top, wheel, wheels.window, nx], outputs=[ties])
        out = wp.zeros((worlds, fields), dtype=wp.float32, device=device, requires_grad=True)
        tape = wp.Tape()
        with tape:
            wp.launch(gradient_kernel, dim=(worlds, ny * nx), device=device,
                      inputs=[*model_state, top, ties, wheel, wheels.window, nx], outputs=[out])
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


def _arguments_key(arguments: list) -> tuple | None:
    """What a launch packs of its arguments: an array's memory, shape, strides, type and gradient; a number's type and
    value (a float's bits, so 0.0 and -0.0 differ). Equal keys pack equal parameters, whichever array objects hold that
    memory now. None where an argument is of another kind (a struct, a vector), which the key does not stand for."""
    key = []
    for value in arguments:
        if isinstance(value, wp.array):
            key.append((value.ptr, value.shape, value.strides, value.dtype,
                        value.grad.ptr if value.grad is not None else None))
        elif isinstance(value, (float, np.floating)):
            key.append((type(value), float(value).hex()))
        elif isinstance(value, (int, np.integer)):
            key.append((type(value), int(value)))
        else:
            return None
    return tuple(key)


def _contiguous_grids(arrays) -> None:
    """The cell kernels address the grids at flat 32-bit offsets (``_grid_load``): each must be contiguous and hold
    fewer than 2**32 cells."""
    for array in arrays:
        if not array.is_contiguous:
            raise ValueError(f"a grid array of shape {array.shape} is not contiguous; the Warp cell kernels need "
                             "contiguous grids (copy it with .contiguous())")
        if array.size >= 2**32:
            raise ValueError(f"a grid array of shape {array.shape} holds {array.size} cells; the Warp cell kernels "
                             f"take fewer than 2**32 (split the worlds into batches)")


def _model(model) -> list:
    """A ``TerrainModel`` as the cell kernels take it: its cell size, initial height, soil index and soil table."""
    _contiguous_grids([model.height_initial, model.soil_index, model.soil_table])
    if model.soil_table.shape[2] != L.SOIL_COLUMNS:  # _table_entry's stride
        raise ValueError(f"a soil table of shape {model.soil_table.shape}; the cell kernels take (rows, soils, "
                         f"{L.SOIL_COLUMNS})")
    return [float(model.cell_size), model.height_initial, model.soil_index, model.soil_table]


def _state(state, rut: bool = False) -> list:
    """A ``TerrainState``'s grids as the cell kernels take them: all five for the soil update (``rut``), else the
    three the stress evaluation reads."""
    grids = [state.height, state.sinkage_max, state.pressure_max, state.recovery, state.displaced] if rut else \
        [state.height, state.sinkage_max, state.displaced]
    _contiguous_grids(grids)
    return grids


def _writes_what_it_reads(model, state_in, state_out) -> bool:
    """Whether the soil update would write into memory it reads (an update in place, or views that overlap): the
    grids' byte ranges, compared."""
    read = [model.height_initial, model.soil_index, *_state(state_in, rut=True)]
    return any(w.ptr < r.ptr + r.capacity and r.ptr < w.ptr + w.capacity for w in _state(state_out, rut=True)
               for r in read)


class WarpDeviceSolver(DeviceSolver):
    """The multisection solve (``multisection``) with its rounds captured as a CUDA graph after their first run
    (``Graphs``; a plain launch loop on the CPU)."""

    def _launch_section(self, last: int) -> None:
        wp.launch(self.backend.section_kernel(self.candidates), dim=self.worlds, device=self.backend._device,
                  inputs=[self.out, *self.codes, last, self.wheels.table, self.bracket])

    @functools.cached_property
    def graphs(self) -> Graphs:
        return Graphs(self.backend)

    def _run(self, rounds: int) -> None:
        self.graphs.launch(rounds, lambda: self._round_launches(rounds), capture=self.backend._device.is_cuda)
