"""The device shells skip the stress evaluation where ``cell_may_touch`` rules a cell out. That is only a speed-up if
the skipped cells' contribution is exactly ``no_contact()``: checked cell by cell on the float64 reference, over
virgin soil, a rut left by a wheel before, braking and driving, a Muro soil and an SCM soil; then each backend's
guarded resultants against the unguarded reference on the same states."""

from __future__ import annotations

import types

import numpy as np
import pytest

from terrasim.analytic.scm import soil_under_law
from terrasim.kernels import layout as L
from terrasim.kernels.backends.numpy_backend import NumpyBackend
from terrasim.kernels.grid_wheel import flat_patch_wheel
from terrasim.kernels.terrain import STATE_FIELDS, state_for_worlds

from .conftest import float_tolerance, with_schedule

SINKAGES = (0.004, 0.017, 0.04)  # light, the paper's load, deep [m]
KAPPAS = (0.6, 1.0, 1.4)  # driving 40 %, rolling, braking -29 %


def _cases(soil, wheel, backend, rutted: bool):
    """(grid wheel, state, wheels) for each sinkage x travel ratio, on a fresh patch or on a rut."""
    probe = flat_patch_wheel(backend, soil, wheel, wheel.radius / 20)
    state = probe.state
    if rutted:  # a wheel at 12 mm sinkage rolled along the patch before: memory, rebound and slip sinkage
        solution = probe.solve(np.array([900.0]), np.array([0.2]))
        state = probe.leave_rut(solution)
    for sinkage in SINKAGES:
        for kappa in KAPPAS:
            table = probe._wheel_table(np.array([wheel.radius - sinkage]), np.array([kappa]), 1)
            yield probe, state, probe._wheels(table)


def _guard_columns(bodies, reference, model, state, wheels):
    """(world index, wheel rows, columns) of every window cell of a launch on host (NumPy) arrays, for the
    reference's ``may_touch`` and ``contact``."""
    w, jj, ii = reference._indices(wheels.shape)
    world = bodies.world(w, model.height_initial, model.soil_index, model.soil_table, state.height, state.height,
                         wheels.window)
    tyre = bodies.wheel(w, wheels.table)
    column = bodies.column(world, tyre, jj, ii, model.cell_size, model.height_initial, model.soil_index,
                           model.soil_table, state.height, state.sinkage_max, state.displaced)
    return w, tyre, column


def _grids(backend, state) -> list:
    """A state's five grids on the host."""
    return [backend.to_numpy(getattr(state, field)) for field in STATE_FIELDS]


def _soils(front_soil):
    return {"muro": front_soil, "scm": soil_under_law(front_soil, "muro-rim-scm")}


@pytest.mark.parametrize("law", ["muro", "scm"])
@pytest.mark.parametrize("rutted", [False, True], ids=["virgin", "rutted"])
def test_cells_ruled_out_contribute_nothing(front_soil, paper_wheel, law, rutted):
    reference = NumpyBackend()
    bodies = reference.bodies(2)
    empty = np.array(bodies.no_contact())
    for probe, state, wheels in _cases(_soils(front_soil)[law], paper_wheel, reference, rutted):
        cell_size = probe.model.cell_size
        w, tyre, column = _guard_columns(bodies, reference, probe.model, state, wheels)
        may_touch = np.broadcast_to(bodies.may_touch(column, tyre, cell_size), w.shape)
        parts = np.stack([np.broadcast_to(p, w.shape) for p in bodies.contact(column, tyre, cell_size)], axis=-1)
        ruled_out = may_touch == 0.0
        assert np.array_equal(parts[ruled_out], np.broadcast_to(empty, parts[ruled_out].shape))
        # and it is a guard worth having: it passes few cells the rim does not press
        touching = parts[..., L.CONTRIBUTION_FIELDS.index("contact_area")] > 0.0
        assert may_touch.sum() <= 1.2 * touching.sum() + 2 * wheels.shape[1]


@pytest.mark.parametrize("rutted", [False, True], ids=["virgin", "rutted"])
def test_guarded_resultants_match_the_reference(backend, front_soil, paper_wheel, rutted):
    reference = NumpyBackend()
    expected = [reference.contact(p.model, state, wheels) for p, state, wheels in _cases(front_soil, paper_wheel,
                                                                                          reference, rutted)]
    got = [backend.contact(p.model, state, wheels) for p, state, wheels in _cases(front_soil, paper_wheel, backend,
                                                                                 rutted)]
    sums = slice(0, L.SUM_COUNT)
    for want, have in zip(expected, got):
        scale = np.max(np.abs(want[:, sums]), axis=1, keepdims=True)  # per world: fields of one magnitude
        # float32 states (the rut) and sums: a few 1e-5 of the largest resultant
        assert np.allclose(have[:, sums], want[:, sums], rtol=0.0, atol=50 * float_tolerance(backend) * scale)


# Warp: whole rows, columns, the band first; Taichi: 1, 2, 3 and 8 lanes per row (3 and 8 leave lanes with fewer
# cells on these windows).
WALKS = {"warp": ("rows", "columns", "band"), "taichi": (1, 2, 3, 8)}


def _walking(backend, walk):
    """``backend`` with both kernels walking the window the ``walk`` way: Warp's ``walk_contact`` / ``walk_fused``, or
    Taichi's interleaved lanes per row (``lanes_*``, not spread further on CUDA)."""
    if backend.name == "warp":
        return with_schedule(backend, walk_contact=walk, walk_fused=walk)
    return with_schedule(backend, lanes_contact=walk, lanes_fused=walk, spread_threads=0)


def test_every_walk_of_the_window_gives_the_same_resultants_and_rut(backend, front_soil, paper_wheel):
    """A window is walked several ways: Warp's blocks by rows, by columns or the band in contact first
    (``walk_contact``, ``walk_fused``), Taichi's threads as interleaved lanes of a row (``lanes_contact``,
    ``lanes_fused``); whole rows on the CPU, per kernel on CUDA. Every walk must visit each cell once: the stress
    evaluation and the fused pass match the float64 reference, and only the order of the float32 sums may differ
    between walks, so the maxima and the soil update must not move a bit."""
    if backend.name not in WALKS:
        pytest.skip("the NumPy reference evaluates every cell at once")
    reference = NumpyBackend()
    for (host, host_state, host_wheels), (probe, state, wheels) in zip(
            _cases(front_soil, paper_wheel, reference, True), _cases(front_soil, paper_wheel, backend, True)):
        want = reference.contact(host.model, host_state, host_wheels)
        scale = np.max(np.abs(want[:, :L.SUM_COUNT]), axis=1, keepdims=True)
        tolerance = 50 * float_tolerance(backend) * scale
        walks = []
        for walk in WALKS[backend.name]:
            walking = _walking(backend, walk)
            stress = walking.contact(probe.model, state, wheels)
            out = state_for_worlds(backend, probe.state, 1)
            fused = walking.contact_and_leave_rut(probe.model, state, out, wheels)
            for have in (stress, fused):
                assert np.allclose(have[:, :L.SUM_COUNT], want[:, :L.SUM_COUNT], rtol=0.0, atol=tolerance), walk
            walks.append((stress[:, L.SUM_COUNT:], fused[:, L.SUM_COUNT:], _grids(backend, out)))
        first = walks[0]
        for walk, other in zip(WALKS[backend.name][1:], walks[1:]):
            assert np.array_equal(other[0], first[0]) and np.array_equal(other[1], first[1]), walk
            for by_first, by_other in zip(first[2], other[2]):
                assert np.array_equal(by_first, by_other), walk


def test_warp_soil_update_share_changes_no_bit(backend, front_soil, paper_wheel):
    """Warp's soil update hands each block a share of a window's cells (``cells_per_block_rut``) and reduces
    nothing: shares of one cell a thread, the default and a whole window a block leave the same rut, bit for bit."""
    if backend.name != "warp":
        pytest.skip("only Warp's shells take the share as a setting")
    for probe, state, wheels in _cases(front_soil, paper_wheel, backend, True):
        ruts = []
        for share in (backend.schedule.block_dim_rut, backend.schedule.cells_per_block_rut,
                      wheels.shape[1] * wheels.shape[2]):
            rut = state_for_worlds(backend, probe.state, 1)
            with_schedule(backend, cells_per_block_rut=share).leave_rut(probe.model, state, rut, wheels)
            ruts.append(_grids(backend, rut))
        for rut in ruts[1:]:
            for field, grid, first in zip(STATE_FIELDS, rut, ruts[0]):
                assert np.array_equal(grid, first), field


def _batch(soil, wheel, backend, rutted: bool):
    """(grid wheel, state, wheels) of all of ``_cases``' sinkages x travel ratios as the worlds of one launch."""
    probe = flat_patch_wheel(backend, soil, wheel, wheel.radius / 20)
    state = probe.state
    if rutted:
        state = probe.leave_rut(probe.solve(np.array([900.0]), np.array([0.2])))
    sinkage, kappa = (np.ravel(x) for x in np.meshgrid(SINKAGES, KAPPAS, indexing="ij"))
    return probe, state, probe._wheels(probe._wheel_table(wheel.radius - sinkage, kappa, sinkage.size))


def test_warp_split_fused_pass_is_the_one_pass(backend, front_soil, paper_wheel):
    """Warp's fused pass may run as two launches split by the contact guard (``split_fused``): the soil update, which
    bounds each world's cells that ``cell_may_touch`` lets through by a box, then the stress evaluation of the box's
    cells only. Against the one pass, 9 worlds in one launch (3 sinkages x driving, rolling, braking), over virgin and
    rutted soil, two walks (whole rows, the band walk): the same rut, bit for bit; the same largest pressure, slippage
    and entry surface; the sums to float32 rounding (the box's cells are added in another order). Each world's box is
    the smallest box that holds the float64 guard's cells, but for cells within rounding of its margin: a box that
    dropped cells in contact would fail the sums."""
    if backend.name != "warp":
        pytest.skip("only Warp's shells split the fused pass")
    from terrasim.kernels.backends.warp_device import BOX_EMPTY
    reference = NumpyBackend()
    bodies = reference.bodies(2)
    for rutted in (False, True):
        probe, state, wheels = _batch(front_soil, paper_wheel, backend, rutted)
        model = probe.model
        worlds, count_y, count_x = wheels.shape
        # the float64 guard on the same (float32) state
        on_host = [types.SimpleNamespace(**{name: backend.to_numpy(getattr(of, name)) for name in names}) for of, names
                   in ((model, ("height_initial", "soil_index", "soil_table")), (state, STATE_FIELDS),
                       (wheels, ("table", "window")))]
        on_host[0].cell_size, on_host[2].shape = model.cell_size, wheels.shape
        w, tyre, column = _guard_columns(bodies, reference, *on_host)
        guard = np.broadcast_to(bodies.may_touch(column, tyre, model.cell_size), w.shape).reshape(
            worlds, count_y, count_x) > 0.0
        for walk in ("rows", "band"):
            runs = []
            for split in ("never", "always"):
                walking = with_schedule(backend, walk_contact=walk, walk_fused=walk, split_fused=split)
                for partial in walking._partials.values():  # no share of an earlier pass stands in for a world's
                    partial.fill_(float("nan"))
                out = state_for_worlds(backend, state, worlds)
                sums = walking.contact_and_leave_rut(model, state, out, wheels)
                runs.append([sums] + _grids(backend, out))
            # the wheel presses at 17 and 40 mm; at 4 mm it rides above the rut (12 mm deep) and touches no cell
            area = runs[0][0][:, L.CONTRIBUTION_FIELDS.index("contact_area")]
            assert np.all(area[len(KAPPAS):] > 0.0) and (rutted or np.all(area > 0.0))
            one_pass, split_pass = runs
            scale = np.max(np.abs(one_pass[0][:, :L.SUM_COUNT]), axis=1, keepdims=True)
            assert np.allclose(split_pass[0][:, :L.SUM_COUNT], one_pass[0][:, :L.SUM_COUNT], rtol=0.0,
                               atol=1e-5 * scale), walk
            assert np.array_equal(split_pass[0][:, L.SUM_COUNT:], one_pass[0][:, L.SUM_COUNT:]), walk
            for field_one, field_split in zip(one_pass[1:], split_pass[1:]):
                assert np.array_equal(field_one, field_split), walk
            # the pass leaves its boxes empty; its first launch alone grows them again, to be read
            device_boxes = walking._boxes_for(worlds)
            assert np.all(backend.to_numpy(device_boxes) == BOX_EMPTY)
            walking._launch_rut(walking.kernels(2).bounding_rut, model, state, state_for_worlds(backend, state, worlds),
                                wheels, device_boxes, "split")
            # a copy: on the CPU to_numpy is a view of the array, which the fill below empties
            boxes = backend.to_numpy(device_boxes).copy()
            device_boxes.fill_(BOX_EMPTY)
            for world in range(worlds):
                rows, columns = np.nonzero(guard[world])
                if rows.size == 0:  # an empty box: no cell
                    assert 1 - boxes[world, 1] - boxes[world, 0] <= 0 or 1 - boxes[world, 3] - boxes[world, 2] <= 0
                    continue
                want = np.array([columns.min(), -columns.max(), rows.min(), -rows.max()])
                assert np.all(np.abs(boxes[world] - want) <= 1), (world, boxes[world], want)


def test_the_split_is_the_default_only_on_cuda_over_large_passes():
    """``split_fused`` "auto": in blocks of 64 the split ran 1.18x the one pass on the dense 8192 x 8192 terrain and
    1.04x at 4096 worlds, but 0.64x on one wheel, and slower on the CPU; so by default it runs on CUDA over passes
    of more than ``split_fused_min_cells`` window cells only. "always" or "never" decides alone, and any other
    setting is refused by name."""
    from terrasim.errors import InputError
    from terrasim.kernels.schedule import WarpSchedule

    cuda = WarpSchedule.default_for("cuda:0")
    least = cuda.split_fused_min_cells
    one_wheel, batch, dense = 103 * 37, 4096 * 103 * 37, 17459 * 103 * 37  # the benchmarks' three sizes
    assert one_wheel < least < batch < dense
    assert cuda.splits(batch) and cuda.splits(dense) and not cuda.splits(one_wheel)
    assert not cuda.splits(least) and cuda.splits(least + 1)
    assert not WarpSchedule.default_for("cpu").splits(dense)  # the CPU: never by default
    assert WarpSchedule(split_fused="always").splits(0) and not WarpSchedule(split_fused="never").splits(dense)
    with pytest.raises(InputError, match=r"^split_fused = 'yes': accepted one of auto, always, never$"):
        WarpSchedule(split_fused="yes")


def test_warp_fused_pass_in_place(backend, front_soil, paper_wheel):
    """A fused pass whose state out is its state in (an update in place) runs the stress evaluation and then the soil
    update (the one pass's band walk and the split would read cells already written), split or not: the same rut as
    a pass into a fresh state, and the same resultants to float32 rounding (the stress evaluation walks the window
    its own way)."""
    if backend.name != "warp":
        pytest.skip("only Warp's shells split the fused pass")
    probe, state, wheels = _batch(front_soil, paper_wheel, backend, True)
    fresh = state_for_worlds(backend, state, wheels.worlds)
    want = backend.contact_and_leave_rut(probe.model, state, fresh, wheels)
    scale = np.max(np.abs(want[:, :L.SUM_COUNT]), axis=1, keepdims=True)
    for split in ("never", "always"):
        in_place = state_for_worlds(backend, state, wheels.worlds)
        have = with_schedule(backend, split_fused=split).contact_and_leave_rut(probe.model, in_place, in_place, wheels)
        assert np.allclose(have[:, :L.SUM_COUNT], want[:, :L.SUM_COUNT], rtol=0.0, atol=1e-5 * scale)
        assert np.array_equal(have[:, L.SUM_COUNT:], want[:, L.SUM_COUNT:])
        for field, grid, expected in zip(STATE_FIELDS, _grids(backend, in_place), _grids(backend, fresh)):
            assert np.array_equal(grid, expected), field
