"""The explicit step's two limits: a P wave must not cross more than a fraction of a cell per step (elastic-wave
limit), nor may a particle (CFL limit). The fixed step of a run is the smaller, unless given; a given step above it
is refused before any work.

    dt_wave = WAVE_COURANT h / sqrt((lambda + 2 mu) / rho)                                           (eq. T1)
    dt_cfl  = ADVECTION_COURANT h / v_max                                                             (eq. T2)

v_max is the fastest the particles are expected to move: the rim's speed relative to the ground (|V| + omega R),
a platen's, and the speed of a free fall over the bin's height (sqrt(2 g H): sand poured or collapsing). The run
checks it: the particles' largest speed is recorded and compared with it (``ParticleRun.check_speeds``).
"""

from __future__ import annotations

import math

from terrasim.errors import InputError

# Fractions of a cell per step. An undamped elastic column (cohesion 1 MPa, so no yield; nu 0.3 and 0.45; 8 particles
# a cell, MLS-MPM with quadratic B-splines) ran 600 steps bounded at up to 0.9 h / c, grew at 1.0 h / c (nu 0.45) and
# blew up at 1.5 h / c: the step is half the measured limit (tests/test_particles_mpm.py::
# test_time_step_limit_is_a_stability_limit runs the column at 3x it). A particle crossing under a third of a cell a
# step stays within its 3 x 3 x 3 stencil's reach.
WAVE_COURANT = 0.5
ADVECTION_COURANT = 0.3


def wave_limit(material, cell_size: float) -> float:
    """eq. T1 [s]."""
    return WAVE_COURANT * cell_size / material.wave_speed


def advection_limit(cell_size: float, speed_bound: float) -> float:
    """eq. T2 [s]; unbounded for particles that never move."""
    return ADVECTION_COURANT * cell_size / speed_bound if speed_bound > 0.0 else math.inf


def free_fall_speed(gravity: float, height: float) -> float:
    """sqrt(2 g H): the speed of sand falling over the bin's height [m/s]."""
    return math.sqrt(2.0 * abs(gravity) * max(height, 0.0))


def time_step_limit(material, cell_size: float, speed_bound: float) -> tuple[float, str]:
    """The largest stable step [s] and which limit sets it ("elastic-wave" or "CFL")."""
    wave, advection = wave_limit(material, cell_size), advection_limit(cell_size, speed_bound)
    return (wave, "elastic-wave") if wave <= advection else (advection, "CFL")


def choose_time_step(material, cell_size: float, speed_bound: float, dt: float | None = None) -> float:
    """``dt`` if given and within the limit, else the limit; an ``InputError`` on ``dt`` when it is above."""
    limit, which = time_step_limit(material, cell_size, speed_bound)
    if dt is None:
        return limit
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and 0.0 < dt <= limit):
        raise InputError("dt", dt, f"a step in (0, {limit:.4g}] s: the {which} limit "
                         f"(elastic wave {wave_limit(material, cell_size):.4g} s at c = {material.wave_speed:.4g} m/s "
                         f"and h = {cell_size:g} m; CFL {advection_limit(cell_size, speed_bound):.4g} s at "
                         f"v_max = {speed_bound:.4g} m/s)")
    return float(dt)
