"""A soil that varies over the terrain: soil constants multiplied, cell by cell, by a lognormal random field,
quantised into equally likely classes, each a soil of the grid's soil table.

The multiplier of cell x is

    (S1) M(x) = exp(s Z(x) - s^2 / 2),   s^2 = ln(1 + cov^2)

with Z a unit Gaussian random field of Gaussian covariance exp(-(r / l)^2) (``roughness.gaussian_field``, eq. R1),
so M has mean 1, coefficient of variation ``cov`` and its logarithm correlation length l. The grid stores soils as a
small table and a per-cell index into it (``TerrainModel.soil_table``, ``soil_index``): a per-cell constant would
need a kernel change, so M is quantised into N classes of equal probability, class c holding the cells with
Phi(Z) in [c / N, (c + 1) / N), whose multiplier is M's mean over the class,

    (S2) m_c = N [Phi(b_c - s) - Phi(a_c - s)],   a_c = Phi^-1(c / N), b_c = Phi^-1((c + 1) / N)

(Phi the standard normal distribution). The classes' edges and values come from the distribution, not from the
draw, so they depend on (cov, N) only: every world of a batch with the same spec shares one soil table, and only
the soil index differs. The quantised multiplier keeps mean 1 exactly; its coefficient of variation is a little
below ``cov`` (``quantised_cov``: 0.294 for a cov of 0.3 at N = 16, 0.484 for 0.5).
"""

from __future__ import annotations

import numpy as np
from scipy import special

from terrasim.analytic.soil import Soil
from terrasim.errors import InputError
from terrasim.scene.roughness import check_correlation_length, gaussian_field


def check_soil_variation(spec, *, cell_size: float, length: float, field: str = "terrain.soil_variation") -> None:
    """A correlation length the grid resolves and the terrain holds (as the roughness's)."""
    check_correlation_length(f"{field}.correlation_length", spec.correlation_length, cell_size, length)


def log_sigma(cov: float) -> float:
    """s of eq. S1: the standard deviation of ln M for a lognormal M of mean 1 and coefficient of variation cov."""
    return float(np.sqrt(np.log1p(cov * cov)))


def class_multipliers(cov: float, classes: int) -> np.ndarray:
    """m_c, the mean multiplier of each of ``classes`` equally likely classes of M (eq. S2)."""
    s = log_sigma(cov)
    edges = special.ndtri(np.arange(classes + 1) / classes)  # -inf, ..., inf
    return classes * (special.ndtr(edges[1:] - s) - special.ndtr(edges[:-1] - s))


def quantised_cov(cov: float, classes: int) -> float:
    """The coefficient of variation of the quantised multiplier (its classes equally likely, their mean 1)."""
    return float(np.std(class_multipliers(cov, classes)))


def soil_classes(spec, shape: tuple[int, int], cell_size: float, rng: np.random.Generator) -> np.ndarray:
    """The (ny, nx) class, 0 to N - 1, of each cell: its unit Gaussian field's value by quantile (eq. S2's classes;
    class c's multiplier is ``class_multipliers(spec.cov, spec.classes)[c]``)."""
    field = gaussian_field(1.0, spec.correlation_length, shape, cell_size, rng, covariance="gaussian")
    return np.minimum((special.ndtr(field) * spec.classes).astype(np.int32), spec.classes - 1)


def varied_soils(soil: Soil, spec, field: str = "terrain.soil_variation") -> list[Soil]:
    """``soil`` with its ``spec.constants`` multiplied by each class's multiplier, one soil per class; a class whose
    constant leaves the soil's range (friction above 5) is an ``InputError`` on ``field``.cov."""
    soils = []
    for number, multiplier in enumerate(class_multipliers(spec.cov, spec.classes)):
        changes = {name: getattr(soil, name) * float(multiplier) for name in spec.constants}
        name = f"{soil.name} {'+'.join(spec.constants)} x{multiplier:.4g} (class {number + 1} of {spec.classes})"
        try:
            soils.append(soil.replace(name=name, **changes))
        except InputError as error:
            raise InputError(f"{field}.cov", spec.cov, f"a coefficient of variation for which every class of "
                             f"{soil.name} is a valid soil (class {number + 1}: {error})") from None
    return soils
