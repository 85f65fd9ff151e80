"""A grid soil from the particle soil's virtual tests (``terrasim calibrate --particles``): plate sinkage tests of two
or more widths fitted by Bekker's law give k_c, k_phi and n; a plane-strain compression test gives the friction
angle the particles show (m_f = tan phi); the cohesion is the sand's. What the tests do not measure (the unloading
curve, the shear rate a, the slip sinkage) stays the starting soil's, and the result says so."""

from __future__ import annotations

import dataclasses
import math

from terrasim.analytic.soil import Soil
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


__all__ = ["calibrate_grid_soil", "Calibration"]
