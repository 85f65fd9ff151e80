"""The grid wheel against the analytic wheel, across cell sizes and backends, over its own rut, and on bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate

from terrasim.analytic import WheelOptions, laws, solve_towed_wheel, solve_wheel
from terrasim.errors import InputError
from terrasim.kernels.grid_wheel import GridWheel
from terrasim.kernels.registry import get_backend
from terrasim.kernels.terrain import build_terrain

from .conftest import PAPER_WHEEL_LOAD, with_schedule

SLIPS = np.array([0.0, 0.1, 0.2, 0.3, 0.4, -0.1, -0.2, -0.3, -0.4])


def grid_wheel(backend, soil, wheel, fraction=50, options=WheelOptions(), margin=6):
    """A fresh flat patch just larger than the wheel, the axle at its centre."""
    dx = wheel.radius / fraction
    model, state = build_terrain(backend, length=2 * wheel.radius + 2 * margin * dx, width=wheel.width + 2 * margin * dx,
                                 cell_size=dx, soils=[soil])
    return GridWheel(model, state, wheel, options=options)


def test_parity_with_the_analytic_wheel_at_r_over_50(backend, front_soil, paper_wheel):
    """Issue 4: sinkage, Q and T within 2 % of the analytic wheel (T: 2 % or 0.5 % of W) at a cell size of R/50."""
    analytic = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, SLIPS)
    grid = grid_wheel(backend, front_soil, paper_wheel).solve(np.full(SLIPS.shape, PAPER_WHEEL_LOAD), SLIPS)
    assert np.all(grid.status == "ok")
    np.testing.assert_allclose(grid.sinkage, analytic.sinkage, rtol=0.02)
    np.testing.assert_allclose(grid.torque, analytic.torque, rtol=0.02)
    tolerance = np.maximum(0.02 * np.abs(analytic.effective_force), 0.005 * PAPER_WHEEL_LOAD)
    assert np.all(np.abs(grid.effective_force - analytic.effective_force) <= tolerance)


def test_towed_skid_within_one_hundredth(backend, front_soil, paper_wheel):
    """Issue 4: the grid's towed skid within 0.01 of the analytic one at R/50 (the issue's figure), and |Q| small
    there. Measured: 8e-5 of a -0.055 skid, so the test holds it to 1e-3 (2 % of the skid), not 0.01 (18 %)."""
    analytic = solve_towed_wheel(front_soil, paper_wheel, np.array([PAPER_WHEEL_LOAD]))
    grid = grid_wheel(backend, front_soil, paper_wheel).solve_towed(np.array([PAPER_WHEEL_LOAD]))
    assert grid.status[0] == "ok"
    assert abs(grid.slip[0] - analytic.slip[0]) < 1e-3
    assert abs(grid.torque[0]) < 1e-3 * PAPER_WHEEL_LOAD * paper_wheel.radius


@pytest.mark.parametrize("backend", ["numpy"], indirect=True)
def test_error_falls_with_cell_size(backend, front_soil, paper_wheel):
    """The largest relative error in sinkage and Q over several slips falls from R/10 to R/100; the observed order
    (least-squares slope of log error against log cell size) is positive. Measured: about 1."""
    slips = np.array([0.0, 0.1, 0.3, -0.1, -0.3])
    analytic = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, slips)
    fractions = np.array([10, 20, 50, 100])
    errors = []
    for fraction in fractions:
        grid = grid_wheel(backend, front_soil, paper_wheel, fraction).solve(np.full(slips.shape, PAPER_WHEEL_LOAD), slips)
        errors.append(max(np.max(np.abs(grid.sinkage / analytic.sinkage - 1)),
                          np.max(np.abs(grid.torque / analytic.torque - 1))))
    order = -np.polyfit(np.log(fractions), np.log(errors), 1)[0]
    print("errors", errors, "observed order", order)
    assert order > 0.5
    assert errors[-1] < errors[0] / 5


def test_backends_agree_to_float32_tolerance(request, front_soil, paper_wheel):
    """numpy (float64) and every selected float32 backend (warp-cpu, taichi-cpu; warp-cuda, taichi-cuda on a GPU):
    the same resultants at a fixed axle height (1e-5 relative) and the same solved sinkage (1e-5 relative)."""
    from terrasim.kernels.registry import parse_backend

    from .conftest import selected_backends

    heights = paper_wheel.radius - np.array([0.015, 0.017, 0.02])
    kappas = np.array([0.8, 1.0, 1.25])
    names = ["numpy"] + [b for b in selected_backends(request.config) if b != "numpy"]
    results, sinkages = {}, {}
    for name in names:
        wheel = grid_wheel(parse_backend(name), front_soil, paper_wheel, 25)
        results[name] = wheel.resultants(heights, kappas)
        sinkages[name] = wheel.solve(np.full(3, PAPER_WHEEL_LOAD), np.array([0.2, 0.0, -0.2])).sinkage
    scale = np.max(np.abs(results["numpy"]), axis=0)
    for name in names[1:]:
        difference = np.abs(results[name] - results["numpy"]) / np.maximum(scale, 1e-30)
        assert difference.max() < 1e-5, (name, difference.max(axis=0))
        np.testing.assert_allclose(sinkages[name], sinkages["numpy"], rtol=1e-5, err_msg=name)


@pytest.mark.parametrize("slip", [0.2, -0.2, -0.03], ids=["driven", "braked", "braked-past-the-peak"])
def test_rut_left_behind_is_sinkage_minus_recovery(backend, front_soil, paper_wheel, slip):
    """After a pass the track is s0 + s_s - u below the original surface (one wheel's term of eq 2); beside the
    track the soil is untouched; the memory holds s0. Driven, the slip sinkage's |j|max is the exit's (the rut
    kernel's swept angle, one acos); braked, the larger of the exit's and the peak's (its own acos, kappa > 1
    only). At -20 % skid the peak slippage is 0; at -3 % it exceeds the exit's, so that case reads the peak."""
    wheel = grid_wheel(backend, front_soil, paper_wheel, 25)
    solution = wheel.solve(np.array([PAPER_WHEEL_LOAD]), np.array([slip]))
    assert solution.sinkage_slip[0] > 1e-4  # the slip sinkage is a part of the rut worth checking
    if slip == -0.03:  # the case is what it says: the peak's slippage, not the exit's, is the largest
        kappa = 1.0 / (1.0 + slip)
        entry, exit_angle = solution.entry_angle[0], solution.exit_angle[0]
        peak = np.arccos(1.0 / kappa)
        peak_slippage = abs(laws.slippage(peak, entry, kappa, paper_wheel.radius))
        assert peak_slippage > 1.5 * abs(laws.slippage(exit_angle, entry, kappa, paper_wheel.radius))
    state = backend_state(backend, wheel.leave_rut(solution))
    j_mid, i_mid = state["height"].shape[1] // 2, state["height"].shape[2] // 2
    rut = -state["height"][0, j_mid, i_mid]
    expected = solution.sinkage[0] - solution.recovery[0]
    # The rut's slip sinkage comes from each column's own closed-form j_max, the reported one from the cell maxima
    # of the wheel's contact: both sample the same law. Measured within 2e-6 m of a 2 cm rut; 1e-5 m is a quarter
    # of the recovery u (30-45 um), so a rut of s + u, or one without its slip sinkage, fails.
    assert abs(rut - expected) < 1e-5
    np.testing.assert_allclose(state["displaced"][0, j_mid, i_mid], solution.sinkage_slip[0], rtol=1e-2)
    np.testing.assert_allclose(state["sinkage_max"][0, j_mid, i_mid], solution.sinkage_static[0], rtol=1e-4)
    assert state["height"][0, 0, i_mid] == 0.0 and state["sinkage_max"][0, 0, i_mid] == 0.0


def backend_state(backend, state):
    return state.to_numpy(backend)


def _second_pass_load(soil, wheel, axle_height, memory, surface_memory):
    """Independent check with the analytic laws: the vertical load carried (normal stress only) by a rigid wheel
    at axle height z_a over a steady rut whose cells remember z_max = ``memory`` (no slip sinkage)."""
    radius, width = wheel.radius, wheel.width
    k, k_u = soil.loading_modulus(width), soil.unloading_modulus(width)
    bottom = -(axle_height - radius)

    def sigma_cos(angle):
        depth = -(axle_height - radius * np.cos(angle))
        memory_here = max(memory, bottom) if angle < 0 else memory
        return laws.pressure(depth, memory_here, k, soil.n, k_u, soil.n_unload) * np.cos(angle)

    return width * radius * integrate.quad(sigma_cos, -0.5, 0.9, points=[0.0], limit=400, epsabs=0, epsrel=1e-10)[0]


@pytest.mark.parametrize("backend", ["numpy", "warp-cpu"], indirect=True)
def test_second_pass_follows_the_reloading_law(backend, front_soil, paper_wheel):
    """Issue 4, multi-pass: over the first wheel's rut a wheel of the same load sinks less (from the surface it
    meets) than the first did, a heavier one sinks further, past the memory; and the load each carries at its
    solved axle height equals what the laws give (reloading up to z_max, virgin loading past it), within 1 %."""
    options = WheelOptions(vertical_balance="normal", slip_sinkage=False)
    soil = front_soil.replace(friction=0.0)  # pure pressure-sinkage: the reloading law alone sets the sinkage
    first = grid_wheel(backend, soil, paper_wheel, 50, options)
    pass_one = first.solve(np.array([PAPER_WHEEL_LOAD]), np.array([0.0]))
    rutted = first.leave_rut(pass_one)
    second = GridWheel(first.model, rutted, paper_wheel, options=options)
    loads = np.array([PAPER_WHEEL_LOAD, 2 * PAPER_WHEEL_LOAD])
    passes = second.solve(loads, np.array([0.0, 0.0]))
    memory = pass_one.sinkage_static[0]
    same, heavier = passes.sinkage_static
    assert same < memory  # reloading is stiff: a smaller increment from the rut surface than the first pass
    assert heavier > same
    depth_same, depth_heavier = -(passes.axle_height - paper_wheel.radius)
    assert memory < depth_same < depth_heavier  # both load past the memory at bottom dead centre
    for axle_height, load in zip(passes.axle_height, loads):
        carried = _second_pass_load(soil, paper_wheel, float(axle_height), memory, memory)
        np.testing.assert_allclose(carried, load, rtol=0.01)


def test_bad_grid_input_is_named(front_soil, paper_wheel):
    backend = get_backend("numpy")
    model, state = build_terrain(backend, length=0.6, width=0.2, cell_size=0.04, soils=[front_soil])
    with pytest.raises(InputError, match="cell_size"):
        GridWheel(model, state, paper_wheel)
    model, state = build_terrain(backend, length=0.6, width=0.06, cell_size=0.003, soils=[front_soil])
    with pytest.raises(InputError, match="wheel.width"):
        GridWheel(model, state, paper_wheel)
    model, state = build_terrain(backend, length=0.6, width=0.2, cell_size=0.003, soils=[front_soil])
    with pytest.raises(InputError, match="wheel position"):
        GridWheel(model, state, paper_wheel, position=(0.05, 0.1))
    with pytest.raises(InputError, match="backend"):
        get_backend("jax")
    with pytest.raises(InputError, match="device"):
        get_backend("numpy", "cuda:0")


def test_a_cuda_device_this_machine_lacks_is_an_input_error_not_a_fallback(monkeypatch):
    """Asking for a device the machine does not have is invalid input naming what it has, before any backend is
    built (its driver's count is simulated: 0 devices, then 2)."""
    from terrasim.kernels import registry

    monkeypatch.setattr(registry, "cuda_device_count", lambda: 0)
    with pytest.raises(InputError, match=r"^device = 'cuda': accepted cpu \(no CUDA device on this machine\)$"):
        get_backend("warp", "cuda")
    monkeypatch.setattr(registry, "cuda_device_count", lambda: 2)
    with pytest.raises(InputError, match=r"^device = 'cuda:2': accepted cpu, cuda:0, cuda:1 \(the CUDA devices on "):
        get_backend("taichi", "cuda:2")


@pytest.mark.parametrize("candidates", [None, 1, 7, 17], ids=["auto", "bisection", "7-section", "17-section"])
def test_device_solve_matches_the_host_root_finder(backend, front_soil, paper_wheel, candidates):
    """The on-device multisection (a CUDA graph in Warp, queued launches in Taichi), with the candidates per round
    its schedule picks for this device, as bisection, with 7 candidates and with 17 (more than Warp unrolls), lands
    on the host's roots: sinkage within float32 resolution of the axle height (1e-6 relative), torque within 1e-4."""
    if backend.device_solver is None:
        pytest.skip(f"{backend.name} solves on the host only")
    if candidates is not None:  # that many whatever the batch
        backend = with_schedule(backend, section_candidates=candidates, section_cells=1 << 40)
    slips = np.array([0.0, 0.2, -0.1, -0.3])
    loads = np.full(slips.shape, PAPER_WHEEL_LOAD)
    host = grid_wheel(backend, front_soil, paper_wheel, 25)
    host.device_solve = False
    device = grid_wheel(backend, front_soil, paper_wheel, 25)
    device.device_solve = True
    a, b = host.solve(loads, slips), device.solve(loads, slips)
    assert np.all(b.status == "ok")
    np.testing.assert_allclose(b.axle_height, a.axle_height, rtol=1e-6)
    np.testing.assert_allclose(b.torque, a.torque, rtol=1e-4)


def test_fused_contact_and_rut_equals_the_two_kernels(backend, front_soil, paper_wheel):
    """One pass that evaluates the stresses, reduces them and writes the rut gives the separate kernels' numbers."""
    wheel = grid_wheel(backend, front_soil, paper_wheel, 25)
    solution = wheel.solve(np.array([PAPER_WHEEL_LOAD]), np.array([0.2]))
    separate_state = wheel.leave_rut(solution, whole_length=False)
    separate_sums = wheel.resultants(solution.axle_height, 0.8)
    fused_sums, fused_state = wheel.resultants_and_rut(solution)
    scale = np.maximum(np.abs(separate_sums), 1e-30)
    assert np.max(np.abs(fused_sums - separate_sums) / scale) < 1e-5
    for name, value in separate_state.to_numpy(backend).items():
        np.testing.assert_allclose(fused_state.to_numpy(backend)[name], value, rtol=1e-6, atol=1e-9, err_msg=name)
