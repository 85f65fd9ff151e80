"""Muro's rigid wheel in equilibrium: driving, braking and towed (pure rolling), vectorised over operating points.

One wheel carries a load W normal to the terrain (an axle is two of them side by side; ``terrasim.vehicle`` builds
on that). For a signed slip (driving slip i >= 0, braking skid i_b <= 0) the solver finds the static sinkage s0 at
which the vertical reaction balances W (docs/model.md §5.9), then reports

- torque Q (eqs 12, 18), driving force Q/R, compaction resistance L (eq 19) and the effective force
  T = (Q/R) cos(theta_e) - L (eq 5 without the slope term W tan(beta), which belongs to the vehicle);
- the sinkage s = s0 + s_s with the slip sinkage s_s of the plate slip-sinkage test (docs/model.md §5.10, reading SS1),
  the recovery u behind the wheel, and the entry and exit angles;
- the stress distributions sigma(theta), tau(theta), j(theta) on request.

The towed wheel runs at the skid where Q = 0 ("calculate repeatedly until the braking torque Qb in equation (18)
becomes zero"), found with a bracketing root finder. All root finds are SciPy's vectorised Chandrupatla
(``scipy.optimize.elementwise.find_root``), so one call solves a whole slip array.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np
from scipy import special
from scipy.optimize import elementwise

from terrasim.analytic import contact, laws, wheel_outputs
from terrasim.analytic.soil import Soil, Wheel
from terrasim.analytic.wheel_outputs import STATUS_OK, STATUS_TOO_SOFT
from terrasim.errors import InputError, check_range

STATUS_NO_CONVERGENCE = "no-convergence"
STATUS_NO_TOWED_EQUILIBRIUM = "no-towed-equilibrium"

# Convergence of the root finds: sinkage to 1e-12 relative (the vertical balance then holds to ~1e-10 of W), the
# towed skid to 1e-12 absolute (|Q| ~ 1e-10 of the driven torque). Tighter only chases rounding noise.
SINKAGE_TOLERANCES = {"xrtol": 1e-12, "xatol": 1e-16}
SKID_TOLERANCES = {"xatol": 1e-12, "xrtol": 0.0}

# Skid bracket for the towed wheel: Q(0) > 0 (a wheel at zero slip still drives, eq 10), and at -0.6 every
# soil of this model is deep in reverse traction, Q < 0.
PAPER_SPEED = 0.0707  # m/s, Table 2's 7.07 cm/s
TOWED_SKID_LOWS = (-0.6, -0.5, -0.4, -0.33, -0.25, -0.2, -0.15, -0.1, -0.05)  # deep ends tried in turn


@dataclasses.dataclass(frozen=True)
class WheelOptions:
    """Readings of the paper that are choices (docs/model.md §5.8-5.10, open in §9). Defaults = set A (§1.3).

    Attributes:
        force_angle: where the wheel's resultant acts in eqs 5-7 and in the normal reaction W - (Q/R) sin(theta_e):
            ``"centroid"`` of the vertical normal pressure (default), ``"entry"`` angle (the literal text), or the
            direction of the normal-stress ``"resultant"``.
        vertical_balance: ``"paper"``: B R int(sigma cos) = W - (Q/R) sin(theta_e) (default); ``"exact"``:
            B R int(sigma cos + tau sin) = W; ``"normal"``: B R int(sigma cos) = W.
        slip_sinkage: add the slip sinkage s_s = c0 sigma_m^c1 |j|max^c2 to the reported sinkage (default True).
        speed: travel speed V [m/s] (default Table 2's 7.07 cm/s); only an SCM soil's damping reads it.
    """

    force_angle: Literal["centroid", "entry", "resultant"] = "centroid"
    vertical_balance: Literal["paper", "exact", "normal"] = "paper"
    slip_sinkage: bool = True
    speed: float = PAPER_SPEED

    def __post_init__(self):
        check_range("options.speed", self.speed, low=0.0, high=100.0)
        if self.force_angle not in ("centroid", "entry", "resultant"):
            raise InputError("options.force_angle", self.force_angle, "one of centroid, entry, resultant")
        if self.vertical_balance not in ("paper", "exact", "normal"):
            raise InputError("options.vertical_balance", self.vertical_balance, "one of paper, exact, normal")


DEFAULT_OPTIONS = WheelOptions()


@dataclasses.dataclass(frozen=True)
class WheelSolution:
    """One wheel at each operating point of the batch, SI. Failed points carry NaN and a ``status`` saying why.

    Attributes:
        load: W, load normal to the terrain [N].
        slip: signed slip: driving slip >= 0, braking skid <= 0 [-].
        sinkage: s = s0 + s_s, sinkage at bottom dead centre [m].
        sinkage_static: s0 [m].
        sinkage_slip: s_s [m].
        recovery: u [m].
        entry_angle: theta_f [rad].
        exit_angle: theta_r [rad].
        force_angle: theta_e [rad].
        pressure_max: sigma_m [Pa].
        torque: Q [N m] (> 0 driving, < 0 braking).
        driving_force: Q / R [N].
        compaction_resistance: L [N].
        effective_force: T = (Q/R) cos(theta_e) - L [N].
        normal_reaction: W - (Q/R) sin(theta_e) under the paper's balance: vertical normal resultant [N].
        vertical_residual: residual of the vertical balance at the solution [N].
        status: ``"ok"`` or the reason the point failed.
    """

    load: np.ndarray
    slip: np.ndarray
    sinkage: np.ndarray
    sinkage_static: np.ndarray
    sinkage_slip: np.ndarray
    recovery: np.ndarray
    entry_angle: np.ndarray
    exit_angle: np.ndarray
    force_angle: np.ndarray
    pressure_max: np.ndarray
    torque: np.ndarray
    driving_force: np.ndarray
    compaction_resistance: np.ndarray
    effective_force: np.ndarray
    normal_reaction: np.ndarray
    vertical_residual: np.ndarray
    status: np.ndarray
    soil: Soil
    wheel: Wheel
    options: WheelOptions

    @property
    def rut_depth(self) -> np.ndarray:
        """s - u, depth of the rut left behind [m] (one wheel's term of eq 2)."""
        return self.sinkage - self.recovery

    @property
    def ok(self) -> np.ndarray:
        return self.status == STATUS_OK

    def distribution(self, count: int = 181) -> contact.Stresses:
        """sigma(theta), tau(theta), j(theta) on ``count`` angles from -theta_r to theta_f, per operating point."""
        state = contact.contact_state(self.sinkage_static, laws.travel_ratio(self.slip), self.soil, self.wheel,
                                      self.options.speed)
        fraction = np.linspace(0.0, 1.0, count)
        span = (state.entry_angle + state.exit_angle)[..., None]
        angle = -state.exit_angle[..., None] + span * fraction
        return contact.stresses_at(
            angle,
            state,
            self.soil,
            self.wheel,
            distance_to_entry=span * (1.0 - fraction),
            distance_from_exit=span * fraction,
        )


def validate_operating_point(load, slip) -> tuple[np.ndarray, np.ndarray]:
    """Broadcast load and slip; reject a non-positive load or a slip outside (-1, 1) naming the value."""
    load, slip = np.broadcast_arrays(np.asarray(load, dtype=float), np.asarray(slip, dtype=float))
    bad_load = ~(np.isfinite(load) & (load > 0.0))
    if np.any(bad_load):
        raise InputError("load", float(load[bad_load].flat[0]), "a load per wheel > 0 N")
    bad_slip = ~(np.isfinite(slip) & (slip > -1.0) & (slip < 1.0))
    if np.any(bad_slip):
        raise InputError("slip", float(slip[bad_slip].flat[0]), "a driving slip in [0, 1) or a braking skid in (-1, 0]")
    return load, slip


def _contact(sinkage_static, kappa, soil: Soil, wheel: Wheel, options: WheelOptions):
    """Contact state and integrals at a static sinkage (no equilibrium imposed)."""
    state = contact.contact_state(sinkage_static, kappa, soil, wheel, options.speed)
    return state, contact.integrate(state, soil, wheel)


def vertical_residual(sinkage_static, kappa, load, soil: Soil, wheel: Wheel, options: WheelOptions = DEFAULT_OPTIONS):
    """Residual of the vertical balance [N] at a static sinkage: the function whose root is the equilibrium."""
    state, totals = _contact(sinkage_static, kappa, soil, wheel, options)
    return wheel_outputs.balance(totals, state.entry_angle, load, wheel.radius, options).vertical_residual


def solve_wheel(
    soil: Soil, wheel: Wheel, load, slip, options: WheelOptions = DEFAULT_OPTIONS
) -> WheelSolution:
    """The wheel's equilibrium at each (load, slip) of the broadcast batch.

    Args:
        soil: terrain-wheel constants (front or rear column of Table 1).
        wheel: radius and width.
        load: W per wheel, normal to the terrain [N], > 0.
        slip: driving slip in [0, 1) or braking skid in (-1, 0].
        options: readings of the paper (``WheelOptions``).

    Returns:
        A ``WheelSolution``; a load the soil cannot carry within the wheel's radius (statically or once the slip
        sinkage is added) gives status ``"sinkage-exceeds-radius"``, a rebound larger than the sinkage (outside the
        soil model) ``"rebound-exceeds-sinkage"``, both with NaN numbers for that point.
    """
    load, slip = validate_operating_point(load, slip)
    sinkage_static, status = _solve_sinkage(laws.travel_ratio(slip), load, soil, wheel, options)
    return _solution_at(sinkage_static, slip, load, status, soil, wheel, options)


def bekker_sinkage_estimate(load, soil: Soil, wheel: Wheel):
    """Static sinkage of a large rigid wheel on virgin soil, W = B k s^n sqrt(2 R s) B(1/2, n+1)/2 [m].

    Bekker's small-angle closed form (front contact only, no shear): a starting bracket for the equilibrium.
    """
    shape = wheel.width * soil.loading_modulus(wheel.width) * np.sqrt(2.0 * wheel.radius) * 0.5 * special.beta(0.5, soil.n + 1.0)
    return np.power(np.asarray(load, dtype=float) / shape, 1.0 / (soil.n + 0.5))


def _solve_sinkage(kappa, load, soil, wheel, options):
    """Static sinkage where the vertical balance holds, for each (kappa, load); status says where it cannot."""
    status = np.full(load.shape, STATUS_OK, dtype=object)
    sinkage_static = np.full(load.shape, np.nan)
    residual = lambda s, k, w: vertical_residual(s, k, w, soil, wheel, options)  # noqa: E731

    # A bracket of [1/2, 2] x Bekker's estimate holds the root almost always and saves most iterations; where it
    # does not, fall back to the whole physical range (0, R].
    guess = bekker_sinkage_estimate(load, soil, wheel)
    low, high = np.minimum(0.5 * guess, 0.5 * wheel.radius), np.minimum(2.0 * guess, wheel.radius)
    both = residual(np.concatenate([low.ravel(), high.ravel()]), np.tile(kappa.ravel(), 2), np.tile(load.ravel(), 2))
    at_low, at_high = both[: low.size].reshape(low.shape), both[low.size:].reshape(low.shape)
    tight = (at_low < 0.0) & (at_high > 0.0)
    low = np.where(tight, low, 1e-12 * wheel.radius)
    high = np.where(tight, high, wheel.radius)
    loose = ~tight
    if np.any(loose):
        carries = np.ones(load.shape, dtype=bool)
        carries[loose] = residual(high[loose], kappa[loose], load[loose]) >= 0.0
        status[~carries] = STATUS_TOO_SOFT
    index = status == STATUS_OK
    if np.any(index):
        root = elementwise.find_root(
            residual, (low[index], high[index]), args=(kappa[index], load[index]), tolerances=SINKAGE_TOLERANCES
        )
        sinkage_static[index] = np.where(root.success, root.x, np.nan)
        failed = status[index]
        failed[~root.success] = STATUS_NO_CONVERGENCE
        status[index] = failed
    return sinkage_static, status


def _solution_at(sinkage_static, slip, load, status, soil, wheel, options) -> WheelSolution:
    """Every reported quantity at the solved static sinkage (NaN where the solve failed), by the relations the grid
    wheel reports with too (``wheel_outputs.quantities``)."""
    safe_sinkage = np.where(status == STATUS_OK, sinkage_static, 0.5 * wheel.radius)
    state, totals = _contact(safe_sinkage, laws.travel_ratio(slip), soil, wheel, options)
    compaction_resistance = wheel.width * laws.compaction_work(safe_sinkage, 0.0, soil.loading_modulus(wheel.width),
                                                               soil.n)  # eq 19
    reported = wheel_outputs.quantities(
        safe_sinkage, totals, compaction_resistance=compaction_resistance, pressure_max=state.pressure_max, slip=slip,
        load=load, soil=soil, radius=wheel.radius, bekker_width=wheel.width, options=options, status=status)
    return WheelSolution(load=load, slip=slip, **reported, soil=soil, wheel=wheel, options=options)


def solve_towed_wheel(soil: Soil, wheel: Wheel, load, options: WheelOptions = DEFAULT_OPTIONS) -> WheelSolution:
    """The towed (pure rolling) wheel: the skid [-] at which Q = 0 [N m], for each load [N] of the batch, with its
    sinkage [m] and resistance [N] as ``solve_wheel`` gives them.

    Without shear strength (m_c = m_f = 0) no torque develops at any skid; the towed wheel then rolls at zero skid.
    """
    load, _ = validate_operating_point(load, 0.0)
    shape = load.shape
    load = load.reshape(-1)  # the root finders work on a flat batch (a scalar load included)
    skid = np.zeros(load.shape)
    status = np.full(load.shape, STATUS_OK, dtype=object)
    if soil.cohesion > 0.0 or soil.friction > 0.0:
        sinkage_static, skid, converged = _towed_newton(load, soil, wheel, options)
        if not np.all(converged):
            rest = ~converged
            skid_rest, status_rest = _towed_bracketed(load[rest], soil, wheel, options)
            skid[rest], status[rest] = skid_rest, status_rest
        skid = np.where(status == STATUS_OK, skid, 0.0)
    solution = solve_wheel(soil, wheel, load.reshape(shape), skid.reshape(shape), options)
    return with_status(solution, np.where(solution.status == STATUS_OK, status.reshape(shape), solution.status))


def _towed_newton(load, soil, wheel, options, iterations: int = 30):
    """Newton's method on the pair (vertical balance, Q = 0) in (s0, i_b), Jacobian by forward differences.

    Why not two nested bracketing solves: the towed wheel is called inside the vehicle's own root find, and the
    nested solve costs ~100 contact integrals a call against ~20 here. Points that do not converge (none seen on
    Table 1 soils) go to the bracketed solver; the Newton result is never returned unconverged.
    """
    scale_force, scale_torque = load, load * wheel.radius

    def residuals(sinkage, skid, weight):
        state, totals = _contact(sinkage, laws.travel_ratio(skid), soil, wheel, options)
        vertical = wheel_outputs.balance(totals, state.entry_angle, weight, wheel.radius, options).vertical_residual
        return vertical, totals.torque

    sinkage = bekker_sinkage_estimate(load, soil, wheel)
    skid = np.full(load.shape, -0.05)
    converged = np.zeros(load.shape, dtype=bool)
    step_skid = 1e-7
    for _ in range(iterations):
        step_sinkage = 1e-7 * sinkage  # relative: tiny loads sink tiny amounts
        size = sinkage.size
        batch_sinkage = np.concatenate([sinkage, sinkage + step_sinkage, sinkage])
        batch_skid = np.concatenate([skid, skid, skid + step_skid])
        vertical, torque = residuals(batch_sinkage, batch_skid, np.tile(load, 3))
        f1, f2 = vertical[:size] / scale_force, torque[:size] / scale_torque
        done = (np.abs(f1) < 1e-11) & (np.abs(f2) < 1e-11)
        converged |= done
        if np.all(converged):
            break
        a = (vertical[size:2 * size] / scale_force - f1) / step_sinkage
        b = (vertical[2 * size:] / scale_force - f1) / step_skid
        c = (torque[size:2 * size] / scale_torque - f2) / step_sinkage
        d = (torque[2 * size:] / scale_torque - f2) / step_skid
        determinant = a * d - b * c
        valid = np.isfinite(determinant) & (np.abs(determinant) > 0.0)
        safe = np.where(valid, determinant, 1.0)
        delta_sinkage = np.where(valid, -(d * f1 - b * f2) / safe, 0.0)
        delta_skid = np.where(valid, -(-c * f1 + a * f2) / safe, 0.0)
        # Damping: at most half the sinkage and 5 % skid per step, and stay in the physical domain.
        factor = np.minimum(1.0, np.minimum(0.5 * sinkage / np.maximum(np.abs(delta_sinkage), 1e-300),
                                            0.05 / np.maximum(np.abs(delta_skid), 1e-300)))
        update = ~converged
        sinkage = np.where(update, np.clip(sinkage + factor * delta_sinkage, 1e-9 * wheel.radius, wheel.radius), sinkage)
        skid = np.where(update, np.clip(skid + factor * delta_skid, -0.9, 0.5), skid)
    converged &= np.isfinite(sinkage) & np.isfinite(skid) & (skid <= 0.0)
    return sinkage, skid, converged


def towed_skid_bracket(torque, load):
    """A bracket [low, 0] of the towed skid for each load, shared by the analytic and the grid wheel.

    ``torque(skid, load)`` is Q over the whole batch. The bracket's deep end is the first skid of ``TOWED_SKID_LOWS``
    where Q is finite and < 0: at the deepest ones a heavy wheel's slip sinkage can pass its radius (a flagged
    point, Q NaN) although the towed skid itself, a few per cent, is far from there.
    Returns (low, bracketed, status): status ``sinkage-exceeds-radius`` where even the rolling wheel (skid 0) sinks
    beyond its radius, ``no-towed-equilibrium`` where no low end gives Q < 0 <= Q(0).
    """
    at_high = torque(np.zeros(load.shape), load)
    low = np.full(load.shape, np.nan)
    pending = np.isfinite(at_high) & (at_high > 0.0)
    for candidate in TOWED_SKID_LOWS:
        if not np.any(pending):
            break
        at_low = torque(np.full(load.shape, candidate), load)
        found = pending & np.isfinite(at_low) & (at_low < 0.0)
        low[found] = candidate
        pending &= ~found
    bracketed = np.isfinite(low)
    status = np.full(load.shape, STATUS_OK, dtype=object)
    status[~bracketed] = np.where(np.isnan(at_high[~bracketed]), STATUS_TOO_SOFT, STATUS_NO_TOWED_EQUILIBRIUM)
    return low, bracketed, status


def _towed_bracketed(load, soil, wheel, options):
    """The towed skid by a bracketing root find on Q(i_b), each evaluation a full sinkage solve."""
    skid = np.zeros(load.shape)

    def torque(skid_trial, load_trial):
        return solve_wheel(soil, wheel, load_trial, skid_trial, options).torque

    low, bracketed, status = towed_skid_bracket(torque, load)
    if np.any(bracketed):
        count = np.count_nonzero(bracketed)
        root = elementwise.find_root(torque, (low[bracketed], np.zeros(count)), args=(load[bracketed],),
                                     tolerances=SKID_TOLERANCES)
        skid[bracketed] = root.x
        failed = status[bracketed]
        failed[~root.success] = STATUS_NO_CONVERGENCE
        status[bracketed] = failed
    return skid, status


def with_status(solution: WheelSolution, status: np.ndarray) -> WheelSolution:
    """The solution with a new status array; every number of a point whose status is not ``ok`` becomes NaN."""
    good = status == STATUS_OK
    changes = {"status": status}
    for field in dataclasses.fields(solution):
        value = getattr(solution, field.name)
        if field.name not in ("load", "slip", "status") and isinstance(value, np.ndarray):
            changes[field.name] = np.where(good, value, np.nan)
    return dataclasses.replace(solution, **changes)
