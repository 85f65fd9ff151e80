"""A grid soil from the particle soil's virtual tests (``terrasim calibrate --particles``): plate sinkage tests of two
or more widths fitted by Bekker's law give k_c, k_phi and n; a plane-strain compression test gives the friction
angle the particles show (m_f = tan phi); the cohesion is the sand's. What the tests do not measure (the unloading
curve, the shear rate a, the slip sinkage) stays the starting soil's, and the result says so."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from terrasim.analytic import laws
from terrasim.analytic.soil import Soil
from terrasim.errors import check_range
from terrasim.particles.material import SandMaterial
from terrasim.particles.soil_tests import BekkerFit, PlateResult, compression_test, fit_bekker, plate_sinkage_test

KEPT = ("k_c_unload", "k_phi_unload", "n_unload", "shear_rate", "slip_sinkage_coefficient",
        "slip_sinkage_pressure_exponent", "slip_sinkage_slippage_exponent")


@dataclasses.dataclass
class Calibration:
    """The fitted grid soil (SI; None where Bekker's law does not fit the plates, the notes say why), Bekker's fit
    with its errors, each plate test, the compression test's friction angle [rad], what was kept from the starting
    soil, and notes."""

    soil: Soil | None
    fit: BekkerFit
    plates: list[PlateResult]
    friction_angle: float
    kept: tuple
    notes: list


def calibrate_grid_soil(start: Soil, material: SandMaterial, plate_widths=(0.05, 0.1), cell_size: float = 0.01,
                        sinkage: float = 0.03, speed: float = 0.05, backend: str = "warp", device: str = "cpu",
                        progress=None) -> Calibration:
    """The grid soil the particle ``material`` stands for: plate tests at ``plate_widths`` [m] on cells of
    ``cell_size`` [m] to ``sinkage`` [m] at ``speed`` [m/s], Bekker's law fitted past half a cell of sinkage; a
    plane-strain compression test for phi (at 10 kPa of confinement, to an axial strain of ten times the
    confinement's elastic strain, at least 4 %: a softer sand needs more to mobilise its friction); ``start``'s other
    constants kept. ``progress(done, total)`` after each
    test."""
    total, notes = len(plate_widths) + 1, []
    plates = []
    for k, width in enumerate(plate_widths):
        plates.append(plate_sinkage_test(material, plate_width=float(width), cell_size=cell_size, sinkage=sinkage,
                                         speed=speed, backend=backend, device=device))
        if progress:
            progress(k + 1, total)
    fit = fit_bekker(plates, least_sinkage=0.5 * cell_size)
    k_c, k_phi = fit.k_c, fit.k_phi
    if k_c < 0.0:  # the soil takes k_c >= 0: 0, k_phi the plates' mean modulus then
        notes.append(f"k_c fitted {k_c:.4g} +- {fit.k_c_error:.2g} N m^-(n+1), below 0: taken as 0, k_phi as the "
                     "plates' mean modulus")
        k_c, k_phi = 0.0, k_phi + k_c * sum(1.0 / float(b) for b in plate_widths) / len(plate_widths)
    confinement = 10.0e3  # Pa, the compression test's sigma_3
    strain = min(0.2, max(0.04, 10.0 * confinement / material.young_modulus))  # well past the elastic strain
    compressed = compression_test("plane_strain", material, confinement=confinement, cell_size=cell_size,
                                  axial_strain=strain, backend=backend, device=device)
    if progress:
        progress(total, total)
    soil = None
    if fit.n > 0.0 and k_phi > 0.0:
        soil = dataclasses.replace(start, name=f"{start.name}-particles", k_c=k_c, k_phi=k_phi, n=fit.n,
                                   cohesion=material.cohesion, friction=math.tan(compressed.friction_angle))
    elif fit.n <= 0.0:  # a plate that bears a constant pressure (rigid-plastic, or the grid's ripple over it)
        notes.append(f"n fitted {fit.n:.3g} +- {fit.n_error:.2g}: the plates bear about the same pressure at every "
                     "sinkage past the first cell, which Bekker's law with n > 0 does not describe; finer cells, a "
                     "softer sand (lower E) or a deeper push resolve the curve")
    else:
        notes.append(f"k_phi fitted {k_phi:.4g} +- {fit.k_phi_error:.2g} N m^-(n+2), not above 0: the narrower plate "
                     "bore so much more than the wider that k_c / b takes all of it; plates of closer widths or a "
                     "finer grid part the two")
    return Calibration(soil, fit, plates, compressed.friction_angle, KEPT, notes)


@dataclasses.dataclass
class SandCalibration:
    """The inverse direction: the particle sand (``material``) whose plates bear ``target``'s Bekker pressure at
    ``sinkage`` [m]; per plate width [m] the particles' pressure, the target's [Pa] and their ratio; the cohesions
    tried [Pa] with the plates' mean log ratio; the compression test's friction angle [rad] against the sand's;
    whether every plate came within ``tolerance``; the plate tests; notes."""

    material: SandMaterial
    target: Soil
    sinkage: float
    pressures: dict
    tried: list
    friction_angle: float
    within: bool
    tolerance: float
    plates: list[PlateResult]
    notes: list


def calibrate_sand_to_soil(target: Soil, plate_widths=(0.08, 0.16), cell_size: float = 0.02, sinkage: float = 0.02,
                           push: float = 0.04, speed: float = 0.2, young_modulus: float = 1.0e7,
                           density: float = 1520.0, tolerance: float = 0.2, rounds: int = 5, backend: str = "warp",
                           device: str = "cpu", progress=None) -> SandCalibration:
    """The particle sand that stands for ``target`` (the inverse of ``calibrate_grid_soil``): its friction angle
    atan(m_f) (checked by a plane-strain compression test), its cohesion [Pa] chosen so that plates of
    ``plate_widths`` [m] pushed to ``push`` [m] at ``speed`` [m/s] on cells of ``cell_size`` [m] bear, at
    ``sinkage`` [m], ``target``'s Bekker pressure: the plates' mean log ratio to it is brought to zero by the secant
    rule over the cohesion (the pressure a cohesive sand bears rises about linearly with c, Prandtl's c N_c), from
    0.05 and 0.15 of the target's mean pressure, at most ``rounds`` tries of every plate. The sand's
    ``young_modulus`` [Pa] and ``density`` [kg/m^3] are given. ``within``: every plate within ``tolerance`` [-] of
    its target (the acceptance's 20 %)."""
    check_range("sinkage", sinkage, low=cell_size, high=push)
    friction = math.atan(target.friction)
    targets = {float(b): float(laws.pressure_loading(sinkage, target.loading_modulus(float(b)), target.n))
               for b in plate_widths}  # eq. 11's loading law
    mean_target = math.exp(sum(math.log(p) for p in targets.values()) / len(targets))
    tried, notes, runs = [], [], {}

    def plates_at(cohesion: float) -> float:
        cohesion = max(cohesion, 0.0)
        material = SandMaterial(density=density, young_modulus=young_modulus, friction_angle=friction,
                                cohesion=cohesion)
        runs[cohesion] = [plate_sinkage_test(material, plate_width=float(b), cell_size=cell_size, sinkage=push,
                                             speed=speed, backend=backend, device=device) for b in plate_widths]
        ratio = sum(math.log(max(_pressure_at(plate, sinkage), 1e-9) / targets[float(plate.width)])
                    for plate in runs[cohesion]) / len(plate_widths)
        tried.append((cohesion, ratio))
        if progress:
            progress(len(tried), rounds + 1)
        return ratio

    a, b = 0.05 * mean_target, 0.15 * mean_target
    fa, fb = plates_at(a), plates_at(b)
    for _ in range(rounds - 2):
        if abs(fb) < 0.02 or fb == fa:
            break
        a, fa, b = b, fb, max(b - fb * (b - a) / (fb - fa), 0.0)  # the secant's next cohesion
        fb = plates_at(b)
    best = min(tried, key=lambda pair: abs(pair[1]))[0]
    material = SandMaterial(density=density, young_modulus=young_modulus, friction_angle=friction, cohesion=best)
    plates = runs[best]
    pressures = {float(plate.width): (_pressure_at(plate, sinkage), targets[float(plate.width)],
                                      _pressure_at(plate, sinkage) / targets[float(plate.width)]) for plate in plates}
    within = all(abs(ratio - 1.0) <= tolerance for *_, ratio in pressures.values())
    if not within:
        ratios = ", ".join(f"{r:.2f}" for *_, r in pressures.values())
        notes.append(f"the plates' pressures at {sinkage:g} m are {ratios} of the target's at the best cohesion "
                     f"{best:.4g} Pa: a Mohr-Coulomb sand bears about one pressure on both plates, where Bekker's "
                     "k_c / b wants the narrower one more")
    compressed = compression_test("plane_strain", material, confinement=10.0e3, cell_size=cell_size,
                                  axial_strain=min(0.2, max(0.04, 10.0 * 10.0e3 / young_modulus)), backend=backend,
                                  device=device)
    if progress:
        progress(rounds + 1, rounds + 1)
    return SandCalibration(material, target, sinkage, pressures, tried, compressed.friction_angle, within, tolerance,
                           plates, notes)


def _pressure_at(plate: PlateResult, sinkage: float) -> float:
    """A plate's pressure at ``sinkage`` [Pa]: the mean of its record over one particle layer's travel about it
    (half a cell: the plate's pressure ripples as it passes each layer of the lattice, two a cell), or the record
    interpolated where no point lies that close."""
    layer = 0.5 * float(plate.summary["cell_size"])
    near = np.abs(np.asarray(plate.sinkage) - sinkage) <= 0.5 * layer
    if near.any():
        return float(np.asarray(plate.pressure)[near].mean())
    return float(np.interp(sinkage, plate.sinkage, plate.pressure))


__all__ = ["calibrate_grid_soil", "calibrate_sand_to_soil", "Calibration", "SandCalibration"]
