"""The grid wheel: Muro's rigid wheel evaluated cell by cell on a ``TerrainModel``, behind the same wheel-model
protocol as the analytic wheel (``terrasim.vehicle.wheel_model``).

A solve finds, for each world, the axle height at which the summed vertical reaction balances the load: a bracketing
root find (SciPy's vectorised Chandrupatla over all worlds) whose every evaluation is one kernel launch and one
reduction. The resultants then go through the same wheel-level relations as the analytic wheel
(``terrasim.analytic.wheel_outputs``), so both report the same quantities. ``leave_rut`` writes what the wheel in
steady rolling leaves behind into a new ``TerrainState``: compaction memory, largest pressure, recovery, slip sinkage.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math

import numpy as np
from scipy.optimize import elementwise

from terrasim.analytic import laws as analytic_laws
from terrasim.analytic import resultants, wheel_outputs
from terrasim.analytic.contact import ContactIntegrals
from terrasim.analytic.soil import Wheel
from terrasim.analytic.wheel import (
    DEFAULT_OPTIONS,
    SKID_TOLERANCES,
    STATUS_NO_CONVERGENCE,
    STATUS_OK,
    STATUS_TOO_SOFT,
    WheelOptions,
    WheelSolution,
    bekker_sinkage_estimate,
    towed_skid_bracket,
    validate_operating_point,
    with_status,
)
from terrasim.analytic.wheel_outputs import QUANTITIES  # noqa: F401 - kernels.gradients reads it from here
from terrasim.errors import InputError, check_range
from terrasim.kernels import layout as L
from terrasim.kernels.backends.base import WheelBatch
from terrasim.kernels.memory import NUMPY_BYTES_PER_SAMPLE, check_fits
from terrasim.kernels.terrain import TerrainModel, TerrainState, state_for_worlds

MAX_CELL_FRACTION = 1.0 / 5.0  # cell size at most R/5: coarser grids cannot resolve the contact


def check_cell_size(field: str, cell_size, radius: float) -> float:
    """The grid's resolution rule, for every caller (the wheel, the rig, a scene, a sweep): a cell at most R/5 of
    the smallest wheel on the grid."""
    try:
        return check_range(field, cell_size, low=0.0, high=MAX_CELL_FRACTION * radius, low_open=True)
    except InputError as error:
        raise InputError(field, cell_size, f"{error.accepted}: R/5 for a wheel of radius {radius:g} m (a coarser "
                         "grid cannot resolve the contact)") from None
def check_window_fits(backend, wheel: Wheel, cell_size: float, samples: int) -> None:
    """On the NumPy backend, which evaluates a wheel's whole window at once, that evaluation fits in memory (an
    ``InputError`` on ``terrain.cell_size`` otherwise); the other backends reduce the window cell by cell."""
    if backend.name == "numpy":
        window = (2.0 * wheel.radius / cell_size + 3) * (wheel.width / cell_size + 3)
        check_fits("terrain.cell_size", cell_size, window * samples * NUMPY_BYTES_PER_SAMPLE,
                   f"NumPy's evaluation of a {window:.3g}-cell wheel window")


# A solved point must close its vertical balance to this fraction of its load. Each sample carries the mean pressure
# over its stretch of rim, so the balance varies continuously with the axle height and the root finder closes it to
# float32 precision (~1e-7 W). A contact spanning only a few samples (a light load on stiff soil: 0.1 mm of sinkage,
# a 10 mm patch in 15 mm cells) can still leave a balance that steps across zero: such a point is flagged, with the
# advice to refine the grid, instead of reported with a wrong sinkage.
BALANCE_TOLERANCE = 1e-3
PATCH_ITERATIONS = 12  # SCM's patch b: fixed-point steps (b moves with l ~ sinkage^(1/2): a few suffice)
PATCH_TOLERANCE = 1e-5  # of the wheel width (1 um for a 10 cm wheel: float32 sinkages move b by ~0.1 um)
STATUS_UNRESOLVED = "contact-unresolved"
DEFAULT_SAMPLES = 2


@dataclasses.dataclass(frozen=True)
class GridWheelSolution(WheelSolution):
    """A ``WheelSolution`` from the grid, with the axle heights and the terrain it stood on (for ``leave_rut``)."""

    axle_height: np.ndarray = None
    grid_wheel: "GridWheel" = None
    bekker_width: np.ndarray = None  # Bekker's b the solve used per point: the width, or SCM's patch 2A/P [m]

    def distribution(self, count: int = 181):  # noqa: D102 - the analytic profile would misrepresent the grid
        raise NotImplementedError("the grid wheel has no analytic stress profile; read the state arrays instead")


def met_surface(sums, axle_height, radius):
    """The surface the wheel meets (the highest touching surface), or its axle-less bottom where none touches."""
    surface = sums[:, L.CONTRIBUTION_FIELDS.index("entry_surface")]
    return np.where(surface > 0.5 * L.NO_SURFACE, surface, axle_height - radius)


def contact_integrals(sums) -> ContactIntegrals:
    """The reduced sums of one wheel per world as the analytic wheel's contact integrals (docs/model.md §7.5)."""
    return ContactIntegrals(**{field.name: sums[:, L.CONTRIBUTION_FIELDS.index(field.name)]
                               for field in dataclasses.fields(ContactIntegrals)})


def wheel_quantities(sums, axle_height, slip, load, soil, wheel: Wheel, options: WheelOptions,
                     bekker_width=None, status=None) -> dict:
    """The wheel-level quantities of one grid wheel per world, from its reduced resultants (host, float64, SI).

    The analytic wheel's relations (``analytic.wheel_outputs.quantities``) at the sinkage below the surface met;
    ``status`` as there: None gives the plain numbers, a pure function of the inputs that
    ``terrasim.kernels.gradients`` differentiates; the solve's status gives the flagged, NaN-masked report.
    """
    radius = wheel.radius
    get = lambda name: sums[:, L.CONTRIBUTION_FIELDS.index(name)]  # noqa: E731
    sinkage_static = met_surface(sums, axle_height, radius) - (axle_height - radius)
    return wheel_outputs.quantities(
        sinkage_static, contact_integrals(sums), compaction_resistance=get("compaction_resistance"),
        pressure_max=get("pressure_max"), slip=slip, load=load, soil=soil, radius=radius,
        bekker_width=wheel.width if bekker_width is None else bekker_width, options=options, status=status)


class GridWheel:
    """One wheel on a soil grid: a ``WheelModel`` for the vehicle solver and the ``terrasim wheel`` job.

    Args:
        model, state: the terrain and its present state (1 or ``worlds`` worlds each).
        wheel: radius and width.
        position: (x, y) of the axle over the terrain [m].
        options: the paper's readings (shared with the analytic wheel).
        samples: sub-cells per cell along x.
        use_upstream: run in the rut of the ``upstream`` wheel passed to ``solve`` (the vehicle's ``memory`` mode);
            otherwise ``upstream`` is ignored (``paper`` mode).
        device_solve: solve the axle heights on the device (multisection, no host round trip per round; a CUDA graph
            in Warp). Default: on CUDA devices; the host's bracketing root finder elsewhere.
        bekker_width: Bekker's b in k_c / b + k_phi: ``"fixed"``, the wheel width (Muro's model), or ``"patch"``,
            SCM's 2A/P of the contact patch (eq S5 of ``terrasim.analytic.scm``), found with the solve by fixed-point
            iteration: the patch is l x B with l = R (sin theta_f + sin theta_r), b = l B / (l + B).
    """

    def __init__(self, model: TerrainModel, state: TerrainState, wheel: Wheel, position: tuple[float, float] | None = None,
                 options: WheelOptions = DEFAULT_OPTIONS, samples: int = DEFAULT_SAMPLES, use_upstream: bool = False,
                 device_solve: bool | None = None, bekker_width: str = "fixed"):
        from terrasim.analytic.scm import check_bekker_width

        self.model, self.state, self.wheel, self.options = model, state, wheel, options
        self.bekker_width = check_bekker_width(bekker_width)
        self._patch_width = None  # per-world b while a patch solve iterates (None: the wheel width)
        self.backend = model.backend
        self.samples = int(samples)
        self.use_upstream = use_upstream
        if position is None:
            position = (model.origin[0] + 0.5 * model.length, model.origin[1] + 0.5 * model.width)
        self.position = (float(position[0]), float(position[1]))
        self._validate()
        self.window, self.window_cells = self._window()
        self.tolerance = 1e-10 if np.dtype(self.backend.dtype) == np.float64 else 4e-8  # axle height [m]
        # Relative precision of this model's forces, for solvers built on it (float32 sums: ~1e-7).
        self.precision = 1e-12 if np.dtype(self.backend.dtype) == np.float64 else 1e-7
        self._device_tables = {}
        self._device_solvers = {}
        on_gpu = str(self.backend.device).startswith("cuda")
        self.device_solve = (on_gpu if device_solve is None else device_solve) and self.backend.device_solver is not None

    # --- geometry -----------------------------------------------------------------------------------------------
    def _validate(self) -> None:
        model, wheel = self.model, self.wheel
        check_cell_size("terrain.cell_size", model.cell_size, wheel.radius)
        if wheel.width > model.width:
            raise InputError("wheel.width", wheel.width, f"<= the terrain width {model.width:g} m")
        if self.samples < 1 or self.samples > 16:
            raise InputError("samples", self.samples, "an integer in [1, 16]")
        check_window_fits(self.backend, wheel, model.cell_size, self.samples)

    def _window(self):
        model, wheel = self.model, self.wheel
        x0, y0 = model.origin
        dx = model.cell_size
        i0 = math.floor((self.position[0] - wheel.radius - x0) / dx) - 1
        j0 = math.floor((self.position[1] - 0.5 * wheel.width - y0) / dx) - 1
        nx = math.ceil(2.0 * wheel.radius / dx) + 3
        ny = math.ceil(wheel.width / dx) + 3
        i0, j0 = max(i0, 0), max(j0, 0)
        inside = (self.position[0] - wheel.radius >= x0 and self.position[0] + wheel.radius <= x0 + model.length
                  and self.position[1] - 0.5 * wheel.width >= y0 and self.position[1] + 0.5 * wheel.width <= y0 + model.width)
        if not inside:
            raise InputError("wheel position", self.position, f"a wheel (R {wheel.radius:g} m, B {wheel.width:g} m) "
                             f"inside the terrain x in [{x0:g}, {x0 + model.length:g}], y in [{y0:g}, {y0 + model.width:g}] m")
        nx, ny = min(nx, model.cell_count_x - i0), min(ny, model.cell_count_y - j0)
        return (i0, j0), (ny, nx)

    def _wheel_table(self, axle_height, kappa, worlds: int) -> np.ndarray:
        (i0, j0), dx = self.window, self.model.cell_size
        table = np.zeros((worlds, L.WHEEL_COLUMNS))
        table[:, L.WHEEL_OFFSET_X] = self.position[0] - (self.model.origin[0] + i0 * dx)
        table[:, L.WHEEL_OFFSET_Y] = self.position[1] - (self.model.origin[1] + j0 * dx)
        table[:, L.WHEEL_AXLE_HEIGHT] = axle_height
        table[:, L.WHEEL_RADIUS] = self.wheel.radius
        table[:, L.WHEEL_WIDTH] = self.wheel.width
        table[:, L.WHEEL_KAPPA] = kappa
        table[:, L.WHEEL_SLIP_SINKAGE] = 1.0 if self.options.slip_sinkage else 0.0
        table[:, L.WHEEL_RUT_FROM], table[:, L.WHEEL_RUT_TO] = -1e9, 1e9
        table[:, L.WHEEL_BEKKER_WIDTH] = self._bekker_width_now()
        table[:, L.WHEEL_SPEED] = self.options.speed
        return table

    def _wheels(self, table: np.ndarray, window=None, window_cells=None) -> WheelBatch:
        """The control of a launch: ``table``'s rows (one a world) over the wheel's window (or ``window``'s corner
        and ``window_cells``)."""
        backend = self.backend
        worlds = table.shape[0]
        (i0, j0) = self.window if window is None else window
        cells = self.window_cells if window_cells is None else window_cells
        # The small per-launch tables are uploaded into arrays kept between launches: a root find makes dozens.
        key = (worlds, i0, j0)
        if key not in self._device_tables:
            origin = np.tile(np.array([[i0, j0]], dtype=np.int32), (worlds, 1))
            self._device_tables[key] = (backend.from_numpy(table), backend.from_numpy(origin, integer=True))
        wheel, window_array = self._device_tables[key]
        backend.assign(wheel, table)
        return WheelBatch(table=wheel, window=window_array, shape=(worlds, *cells), samples=self.samples)

    # --- evaluation ---------------------------------------------------------------------------------------------
    def resultants(self, axle_height, kappa, state: TerrainState | None = None) -> np.ndarray:
        """Per-world contributions (worlds, CONTRIBUTION_COUNT) at given axle heights [m] and travel ratios."""
        axle_height = np.atleast_1d(np.asarray(axle_height, dtype=float))
        kappa = np.broadcast_to(np.asarray(kappa, dtype=float), axle_height.shape)
        table = self._wheel_table(axle_height, kappa, axle_height.size)
        return self.backend.contact(self.model, self.state if state is None else state, self._wheels(table))

    def _residual(self, axle_height, kappa, load, state: TerrainState):
        sums = self.resultants(axle_height, kappa, state)
        radius = self.wheel.radius
        entry = resultants.entry_angle(met_surface(sums, axle_height, radius) - (axle_height - radius), radius)
        return wheel_outputs.balance(contact_integrals(sums), entry, load, radius, self.options).vertical_residual

    def surface_ahead(self, state: TerrainState | None = None) -> np.ndarray:
        """The highest present surface in the wheel's track ahead of its axle, per world [m]: where a wheel set down
        here would meet the soil."""
        state = self.state if state is None else state
        (i0, j0), (ny, nx) = self.window, self.window_cells
        height = self.backend.to_numpy(state.height)[:, j0:j0 + ny, i0:i0 + nx]
        x = self.model.origin[0] + (i0 + np.arange(nx) + 0.5) * self.model.cell_size
        y = self.model.origin[1] + (j0 + np.arange(ny) + 0.5) * self.model.cell_size
        track = np.abs(y - self.position[1]) <= 0.5 * self.wheel.width
        ahead = (x >= self.position[0]) & (x <= self.position[0] + self.wheel.radius)
        return height[:, track][:, :, ahead].max(axis=(1, 2))

    def _surface_range(self, state: TerrainState, worlds: int):
        """Lowest and highest surface in the window, per world (read once per state: states are not mutated)."""
        key = id(state.height)
        if getattr(self, "_range_key", None) != key:
            (i0, j0), (ny, nx) = self.window, self.window_cells
            height = self.backend.to_numpy(state.height)[:, j0:j0 + ny, i0:i0 + nx]
            self._range = (height.min(axis=(1, 2)), height.max(axis=(1, 2)))
            self._range_key = key
        low, high = self._range
        return np.broadcast_to(low, (worlds,)).copy(), np.broadcast_to(high, (worlds,)).copy()

    def _state_for(self, upstream, worlds: int) -> TerrainState:
        if self.use_upstream and upstream is not None:
            return upstream.grid_wheel.leave_rut(upstream, whole_length=True)
        return self.state

    # --- the protocol -------------------------------------------------------------------------------------------
    def solve(self, load, slip, upstream=None) -> GridWheelSolution:
        """The wheel in equilibrium at each (load [N], signed slip); one world per operating point."""
        load, slip = validate_operating_point(load, slip)
        return self._at_patch_width(lambda: self._solve_at_width(load, slip, upstream), load.size)

    def _at_patch_width(self, solve_at_width, worlds: int) -> GridWheelSolution:
        """``solve_at_width()`` at the wheel width, or for SCM's patch b (eq S5) at the fixed point b = b(patch of
        the solution at b): each pass a whole solve at one b (smooth in its inputs), b then updated from the entry
        and exit angles. It contracts by ~0.15 per pass."""
        if self.bekker_width == "fixed":
            return solve_at_width()
        from terrasim.analytic.scm import rectangle_bekker_width

        width = np.full(worlds, self.wheel.width)
        try:
            for _ in range(PATCH_ITERATIONS):
                self._patch_width = width
                solution = solve_at_width()
                entry = np.asarray(solution.entry_angle, dtype=float).reshape(-1)
                exit_angle = np.asarray(solution.exit_angle, dtype=float).reshape(-1)
                length = self.wheel.radius * (np.sin(entry) + np.sin(exit_angle))
                updated = np.where(np.isfinite(length), rectangle_bekker_width(length, self.wheel.width), width)
                settled = np.max(np.abs(updated - width)) <= PATCH_TOLERANCE * self.wheel.width
                width = updated
                if settled:
                    return solution  # it carries the b it was solved at
            return with_status(solution, np.where(solution.status == STATUS_OK, STATUS_NO_CONVERGENCE,
                                                  solution.status))
        finally:
            self._patch_width = None

    def _bekker_width_now(self):
        """Bekker's b of the present evaluation: the patch b being iterated or solved at, else the wheel width."""
        return self.wheel.width if self._patch_width is None else self._patch_width

    @contextlib.contextmanager
    def _width_of(self, solution):
        """Evaluate at the Bekker width a solution was solved at (SCM's patch b; the wheel width otherwise)."""
        if self.bekker_width == "fixed" or solution.bekker_width is None:
            yield
            return
        self._patch_width = np.asarray(solution.bekker_width, dtype=float).reshape(-1)
        try:
            yield
        finally:
            self._patch_width = None

    def _solve_at_width(self, load, slip, upstream=None) -> GridWheelSolution:
        """``solve`` at the present Bekker width (``_patch_width``, or the wheel width)."""
        load, slip = validate_operating_point(load, slip)
        shape = load.shape
        load, slip = load.reshape(-1), slip.reshape(-1)
        worlds = load.size
        state = self._state_for(upstream, worlds)
        if state.worlds not in (1, worlds):
            raise InputError("worlds", worlds, f"1 or {state.worlds} operating points (the terrain's world count)")
        kappa = analytic_laws.travel_ratio(slip)
        status = np.full(worlds, STATUS_OK, dtype=object)
        axle = np.full(worlds, np.nan)

        low_surface, high_surface = self._surface_range(state, worlds)
        radius = self.wheel.radius
        # Every evaluation runs all worlds (one fixed-size launch); the root finder sees the worlds still active.
        trial = high_surface + radius  # no contact anywhere

        def residual(axle_active, which):
            which = which.astype(int)
            trial[which] = axle_active
            return self._residual(trial, kappa, load, state)[which]

        everyone = np.arange(worlds, dtype=float)
        deepest = low_surface + 0.001 * radius  # the axle almost down at the lowest surface: sinkage ~ R
        if self.device_solve:
            return _reshape(self._solve_on_device(load, slip, kappa, deepest, trial.copy(), state), shape)
        carries = residual(deepest, everyone) > 0.0
        status[~carries] = STATUS_TOO_SOFT
        if np.any(carries):
            index = np.flatnonzero(carries)
            soil = self.soil
            guess = bekker_sinkage_estimate(load[index], soil, self.wheel)
            low, high = deepest[index], high_surface[index] + radius
            # Try a narrow bracket first, [2, 1/2] x Bekker's sinkage, as the analytic wheel. It depends on the
            # inputs only (no warm start from the last solve): the same inputs give the same outputs bit for bit,
            # whatever was solved before (a warm start saved ~6 % of a vehicle solve and broke that).
            tight_low, tight_high = high - 2.0 * guess, high - 0.5 * guess
            tight = (tight_low > low) & (residual(tight_low, index.astype(float)) > 0.0) & (
                residual(tight_high, index.astype(float)) < 0.0)
            low, high = np.where(tight, tight_low, low), np.where(tight, tight_high, high)
            root = elementwise.find_root(residual, (low, high), args=(index.astype(float),),
                                         tolerances={"xatol": self.tolerance, "xrtol": 0.0})
            axle[index] = np.where(root.success, root.x, np.nan)
            failed = status[index]
            failed[~root.success] = STATUS_NO_CONVERGENCE
            status[index] = failed
        solution = self._solution(axle, slip, load, status, state)
        return _reshape(self._flag_steps(solution, axle, kappa, load, state), shape)

    def _flag_steps(self, solution, axle, kappa, load, state):
        """Flag solved points whose vertical balance steps across zero (``STATUS_UNRESOLVED``).

        A point balanced within ``BALANCE_TOLERANCE`` passes. One that is not may still be resolved: a light wheel
        on the steep reloading branch of a rut changes its balance by ~1e7 N/m, so a float32 axle height (7.5e-9 m
        apart) cannot close it better. It passes where the balance is linear through the root at the root finder's
        resolution (a small second difference over +-``4 tolerance``); a step across zero is not."""
        open_points = (solution.status == STATUS_OK) & ~(np.abs(solution.vertical_residual) <= BALANCE_TOLERANCE * load)
        if not np.any(open_points):
            return solution
        step = 4.0 * self.tolerance
        safe = np.where(open_points, axle, solution.axle_height if solution.axle_height is not None else axle)
        safe = np.where(np.isfinite(safe), safe, self.wheel.radius)
        above, below = (self._residual(safe + sign * step, kappa, load, state) for sign in (1.0, -1.0))
        here = solution.vertical_residual
        curvature = np.abs(above + below - 2.0 * here)
        linear = curvature <= 0.25 * np.abs(above - below)
        within = np.abs(here) <= np.abs(above - below)  # no farther from zero than one resolution step moves it
        stepped = open_points & ~(linear & within)
        if not np.any(stepped):
            return solution
        return with_status(solution, np.where(stepped, STATUS_UNRESOLVED, solution.status))

    def _solve_on_device(self, load, slip, kappa, low, high, state):
        """Multisection on the device over [low, high]; a point whose balance does not close at the end is reported
        (too soft where the bracket's deep end could not carry it)."""
        from terrasim.kernels.physics.resultants import BALANCE_CODES, FORCE_ANGLE_CODES

        worlds = load.size
        table = self._wheel_table(0.5 * (low + high), kappa, worlds)
        key = (worlds, id(state.height))
        if key not in self._device_solvers:
            self._device_solvers = {key: self.backend.device_solver(
                self.backend, self.model, state, self._wheels(table), FORCE_ANGLE_CODES[self.options.force_angle],
                BALANCE_CODES[self.options.vertical_balance])}
        solver = self._device_solvers[key]
        # First a bracket of [2, 1/2] x Bekker's sinkage below the highest surface (21 steps to float32 precision);
        # where the balance does not close there, the whole range.
        soil = self.soil
        guess = bekker_sinkage_estimate(load, soil, self.wheel)
        near_low, near_high = np.maximum(high - 2.0 * guess, low), high - 0.5 * guess  # axle heights
        axle, sums = solver.solve(load, near_low, near_high, table, steps=22)
        solution = self._solution(axle, slip, load, np.full(worlds, STATUS_OK, dtype=object), state, sums)
        # Retried on the whole range: points not balanced, or flagged outside the model (maybe at a bracket end).
        retry = ~(np.abs(solution.vertical_residual) <= BALANCE_TOLERANCE * load)
        if np.any(retry):
            axle_wide, sums_wide = solver.solve(load, low, high, table)
            axle, sums = np.where(retry, axle_wide, axle), np.where(retry[:, None], sums_wide, sums)
            solution = self._solution(axle, slip, load, np.full(worlds, STATUS_OK, dtype=object), state, sums)
        # (points flagged outside the model by _solution keep their flag: they are balanced, just not valid)
        # (multisection always closes onto a sign change: an unbalanced end is the deep end or a jump)
        failed = (solution.status == STATUS_OK) & ~(np.abs(solution.vertical_residual) <= BALANCE_TOLERANCE * load)
        deep = failed & (axle - low < 1e-6)  # the bracket's deep end could not carry the load
        if np.any(deep):
            solution = with_status(solution, np.where(deep, STATUS_TOO_SOFT, solution.status))
        return self._flag_steps(solution, axle, kappa, load, state)

    def _solution(self, axle, slip, load, status, state, sums=None) -> GridWheelSolution:
        """Every reported quantity at the solved axle heights (``sums``: their resultants, if already reduced)."""
        good = status == STATUS_OK
        safe_axle = np.where(good, axle, self.wheel.radius)
        if sums is None:
            sums = self.resultants(safe_axle, analytic_laws.travel_ratio(slip), state)
        soil = self.soil
        reported = wheel_quantities(sums, safe_axle, slip, load, soil, self.wheel, self.options,
                                    self._bekker_width_now(), status)
        return GridWheelSolution(
            load=load, slip=slip, **reported, soil=soil, wheel=self.wheel, options=self.options,
            axle_height=np.where(reported["status"] == STATUS_OK, axle, np.nan), grid_wheel=self,
            bekker_width=np.broadcast_to(self._bekker_width_now(), np.shape(load)).copy(),
        )

    def sensitivities(self, solution, parameters, outputs, towed: bool = False) -> dict:
        """d(output)/d(parameter) at a solution of this wheel: Warp's tape and the implicit-function theorem
        (``terrasim.kernels.gradients``)."""
        from terrasim.kernels.gradients import grid_wheel_sensitivities

        return grid_wheel_sensitivities(solution, parameters, outputs, towed=towed)

    @functools.cached_property
    def soil(self):
        """The soil under the axle (its constants are the ones reported and differentiated). Looked up once: the
        model and the position are fixed for the wheel's life, and the lookup copies the soil map to the host."""
        return self.model.soils[self.model.soil_index_at(*self.position)]

    def solve_towed(self, load, upstream=None) -> GridWheelSolution:
        """The towed wheel: the skid at which Q = 0, bracketed in [-0.6, 0] as the analytic wheel does."""
        load, _ = validate_operating_point(load, 0.0)
        return self._at_patch_width(lambda: self._solve_towed_at_width(load, upstream), load.size)

    def _solve_towed_at_width(self, load, upstream=None) -> GridWheelSolution:
        shape = load.shape
        load = load.reshape(-1)
        patch = self._patch_width  # per world; the root finder evaluates subsets of the worlds, each at its own b

        def torque(skid, weight, width=patch):
            self._patch_width = width
            try:
                return self._solve_at_width(weight, skid, upstream).torque
            finally:
                self._patch_width = patch

        low, bracketed, status = towed_skid_bracket(torque, load)
        skid = np.zeros(load.shape)
        if np.any(bracketed):
            count = int(bracketed.sum())
            extra = () if patch is None else (np.asarray(patch)[bracketed],)
            root = elementwise.find_root(torque, (low[bracketed], np.zeros(count)), args=(load[bracketed], *extra),
                                         tolerances=dict(SKID_TOLERANCES, xatol=1e-6))
            skid[bracketed] = root.x
            failed = status[bracketed]
            failed[~root.success] = STATUS_NO_CONVERGENCE
            status[bracketed] = failed
        solution = self._solve_at_width(load, np.where(status == STATUS_OK, skid, 0.0), upstream)
        solution = with_status(solution, np.where(solution.status == STATUS_OK, status, solution.status))
        return _reshape(solution, shape)

    # --- soil update --------------------------------------------------------------------------------------------
    def resultants_and_rut(self, solution: GridWheelSolution):
        """The resultants at the solved axle heights and the rut the wheel leaves in its window, in one fused pass
        (stress evaluation, reduction and soil update together): (sums, new state)."""
        return _fused(self, solution)

    def leave_rut(self, solution: GridWheelSolution, *, whole_length: bool = True, passed=None,
                  state: TerrainState | None = None) -> TerrainState:
        """The state after the wheel rolled steadily, at the solved axle heights, along its track; one world per
        operating point of ``solution``.

        Args:
            whole_length: the rut runs the whole length of the terrain (a steady pass), else only the window.
            passed: (x_from, x_to) [m], scalars or one per world: write only the cells whose centre bottom dead
                centre passed over, for a traverse step (overrides ``whole_length``).
            state: the state to start from (default: the wheel's own).
        """
        axle = np.asarray(solution.axle_height, dtype=float).reshape(-1)
        kappa = analytic_laws.travel_ratio(np.asarray(solution.slip, dtype=float).reshape(-1))
        worlds = axle.size
        lifted = np.where(np.isfinite(axle), axle, 1e3)  # points that did not solve leave nothing
        state_in = self.state if state is None else state
        state_out = state_for_worlds(self.backend, state_in, worlds)
        window, cells = self.window, self.window_cells
        with self._width_of(solution):
            table = self._wheel_table(lifted, kappa, worlds)
        if passed is not None:
            corner = self.model.origin[0] + window[0] * self.model.cell_size
            table[:, L.WHEEL_RUT_FROM], table[:, L.WHEEL_RUT_TO] = passed[0] - corner, passed[1] - corner
        elif whole_length:
            window, cells = (0, window[1]), (cells[0], self.model.cell_count_x)
            table[:, L.WHEEL_OFFSET_X] = self.position[0] - self.model.origin[0]
        self.backend.leave_rut(self.model, state_in, state_out, self._wheels(table, window, cells))
        return state_out


def _fused(wheel: "GridWheel", solution: GridWheelSolution):
    axle = np.asarray(solution.axle_height, dtype=float).reshape(-1)
    kappa = analytic_laws.travel_ratio(np.asarray(solution.slip, dtype=float).reshape(-1))
    state_out = state_for_worlds(wheel.backend, wheel.state, axle.size)
    with wheel._width_of(solution):
        table = wheel._wheel_table(np.where(np.isfinite(axle), axle, 1e3), kappa, axle.size)
    sums = wheel.backend.contact_and_leave_rut(wheel.model, wheel.state, state_out, wheel._wheels(table))
    return sums, state_out


def _reshape(solution: GridWheelSolution, shape) -> GridWheelSolution:
    if shape == np.shape(solution.load):
        return solution
    changes = {f.name: np.reshape(getattr(solution, f.name), shape) for f in dataclasses.fields(solution)
               if isinstance(getattr(solution, f.name), np.ndarray) and np.size(getattr(solution, f.name)) == np.prod(shape)}
    return dataclasses.replace(solution, **changes)


def flat_patch_wheel(backend, soil, wheel: Wheel, cell_size: float, options: WheelOptions = DEFAULT_OPTIONS,
                     samples: int = DEFAULT_SAMPLES, margin_cells: int = 6, bekker_width: str = "fixed") -> GridWheel:
    """A wheel at the centre of a fresh, flat patch of one soil just larger than its footprint, on cells of
    ``cell_size`` [m] with ``margin_cells`` around it: the grid twin of the analytic wheel (``terrasim wheel --model
    grid``, the vehicle in ``paper`` mode); its ``solve(load [N], slip [-])`` gives what ``solve_wheel`` does."""
    from terrasim.kernels.terrain import build_terrain

    margin = margin_cells * cell_size
    model, state = build_terrain(backend, length=2.0 * wheel.radius + 2.0 * margin, width=wheel.width + 2.0 * margin,
                                 cell_size=cell_size, soils=[soil])
    return GridWheel(model, state, wheel, options=options, samples=samples, bekker_width=bekker_width)
