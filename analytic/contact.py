"""The stress distribution around a rigid wheel at a given static sinkage and travel ratio, and its integrals.

Geometry (docs/model.md §5.1): theta is the central angle from bottom dead centre, positive towards the direction of
travel; the wheel touches the soil from the exit angle -theta_r to the entry angle theta_f,
theta_f = arccos(1 - s0/R), theta_r = arccos(1 - u/R), u the recovery. The front part (0 <= theta <= theta_f) loads
virgin soil; the rear part (-theta_r <= theta < 0) unloads it along the unloading curve from the rebounded surface.

The contact is split at the points where a law changes branch (theta = 0; theta_p, the slippage peak of a braked
wheel; theta_q, the onset of reverse traction), and each piece is integrated with the tanh-sinh rule of
``analytic.quadrature``. Everything is vectorised over the leading (batch) shape of ``sinkage_static`` and ``kappa``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from terrasim.analytic import laws, resultants
from terrasim.analytic.quadrature import DEFAULT_RULE, Rule
from terrasim.analytic.soil import Soil, Wheel


@dataclasses.dataclass(frozen=True)
class ContactState:
    """Per-wheel quantities that fix the stress distribution (arrays of the batch shape).

    Attributes:
        sinkage_static: s0, sinkage of the static pressure-sinkage law at bottom dead centre [m].
        kappa: travel ratio V / (R omega) [-].
        entry_angle: theta_f [rad].
        pressure_max: sigma_m = k s0^n, the pressure at bottom dead centre [Pa].
        recovery: u, rebound of the surface behind the wheel [m].
        exit_angle: theta_r (the contact ends at -theta_r) [rad].
        peak_angle: theta_p clipped to [0, theta_f] for a braked wheel, -inf for driving [rad].
        slippage_peak: j_p, slippage at theta_p (0 when theta_p >= theta_f, unused when driving) [m].
        reverse_angle: theta_q, where the slippage has fallen to j_q (clipped to the contact) [rad].
        speed: travel speed V [m/s], for the damping of an SCM soil (the rim sinks at V tan(theta)).
    """

    sinkage_static: np.ndarray
    kappa: np.ndarray
    entry_angle: np.ndarray
    pressure_max: np.ndarray
    recovery: np.ndarray
    exit_angle: np.ndarray
    peak_angle: np.ndarray
    slippage_peak: np.ndarray
    reverse_angle: np.ndarray
    speed: float = 0.0


@dataclasses.dataclass(frozen=True)
class Stresses:
    """Normal stress, shear stress and slippage at a set of angles (batch shape + one axis of angles)."""

    angle: np.ndarray
    pressure: np.ndarray
    shear: np.ndarray
    slippage: np.ndarray


@dataclasses.dataclass(frozen=True)
class ContactIntegrals:
    """Resultants of one wheel's contact stresses (batch shape).

    Attributes:
        normal_vertical: B R integral of sigma cos(theta): vertical resultant of the normal stress [N].
        normal_horizontal: B R integral of sigma sin(theta): its horizontal resultant (backwards positive) [N].
        normal_moment: B R integral of sigma cos(theta) sin(theta): first moment of the vertical normal stress [N].
        torque: Q = B R^2 integral of tau (eqs 12, 18) [N m].
        shear_vertical: B R integral of tau sin(theta): vertical resultant of the shear stress [N].
    """

    normal_vertical: np.ndarray
    normal_horizontal: np.ndarray
    normal_moment: np.ndarray
    torque: np.ndarray
    shear_vertical: np.ndarray


def contact_state(sinkage_static, kappa, soil: Soil, wheel: Wheel, speed: float = 0.0) -> ContactState:
    """Entry, exit, peak and reverse-onset angles for each (s0, kappa) of the batch."""
    sinkage_static, kappa = np.broadcast_arrays(
        np.asarray(sinkage_static, dtype=float), np.asarray(kappa, dtype=float)
    )
    radius = wheel.radius
    modulus = soil.loading_modulus(wheel.width)
    unloading_modulus = soil.unloading_modulus(wheel.width)
    entry_angle = resultants.entry_angle(sinkage_static, radius)
    pressure_max = laws.pressure_loading(sinkage_static, modulus, soil.n)
    rebound = laws.recovery(pressure_max, unloading_modulus, soil.n_unload)
    exit_angle = resultants.exit_angle(rebound, radius)

    peak_angle = np.minimum(laws.peak_angle(kappa), entry_angle)
    braking = kappa > 1.0
    peak_for_braking = np.where(braking, peak_angle, 0.0)
    slippage_peak = np.where(braking, laws.slippage(peak_for_braking, entry_angle, kappa, radius), 0.0)
    reverse_angle = _reverse_onset_angle(
        braking, peak_for_braking, entry_angle, exit_angle, kappa, slippage_peak, soil.shear_rate, radius
    )
    return ContactState(
        sinkage_static=sinkage_static,
        kappa=kappa,
        entry_angle=entry_angle,
        pressure_max=pressure_max,
        recovery=rebound,
        exit_angle=exit_angle,
        peak_angle=peak_angle,
        slippage_peak=slippage_peak,
        reverse_angle=reverse_angle,
        speed=speed,
    )


def _reverse_onset_angle(braking, peak, entry, exit_angle, kappa, slippage_peak, shear_rate, radius):
    """theta_q in [-theta_r, theta_p] where j(theta_q) = j_q; -theta_r where reverse traction never starts.

    Between theta_p and the exit the slippage falls monotonically (theta_r < theta_p in every case this model meets),
    so the root is bracketed by [-theta_r, theta_p]. Solved by Newton's method on the closed-form j with its exact
    derivative, kept inside the bracket by bisection. Why not SciPy's root finder: this runs inside every contact
    evaluation, where ``elementwise.find_root``'s per-call overhead was 80 % of a wheel solve.
    """
    onset = laws.reverse_onset_slippage(slippage_peak, shear_rate)
    lower = -exit_angle
    gap = lambda angle: laws.slippage(angle, entry, kappa, radius) - onset  # noqa: E731
    # eq 17 (theta_p at or beyond the entry, j_p = j_q = 0): reverse traction from the entry on.
    reverse_angle = np.where(braking, np.where(peak >= entry, entry, lower), 0.0)
    needs_root = braking & (peak < entry) & (gap(lower) < 0.0) & (peak > lower)
    if not np.any(needs_root):
        return reverse_angle
    low, high = lower[needs_root], peak[needs_root]
    entry, kappa, onset = entry[needs_root], kappa[needs_root], onset[needs_root]
    angle = 0.5 * (low + high)
    for _ in range(60):
        value = laws.slippage(angle, entry, kappa, radius) - onset
        low = np.where(value < 0.0, angle, low)
        high = np.where(value >= 0.0, angle, high)
        slope = radius * (kappa * np.cos(angle) - 1.0)  # dj/dtheta, > 0 on the bracket
        step = np.divide(value, slope, out=np.zeros_like(value), where=slope > 0.0)
        newton = angle - step
        inside = (newton > low) & (newton < high)
        updated = np.where(inside, newton, 0.5 * (low + high))
        converged = np.abs(updated - angle) <= 4.0 * np.finfo(float).eps * np.maximum(np.abs(updated), 1e-3)
        angle = updated
        if np.all(converged):
            break
    reverse_angle = reverse_angle.copy()
    reverse_angle[needs_root] = angle
    return reverse_angle


def stresses_at(angle, state: ContactState, soil: Soil, wheel: Wheel, *, distance_to_entry=None, distance_from_exit=None):
    """sigma, tau and j at the given angles (batch shape + angles axis); zero outside the contact.

    ``distance_to_entry`` (theta_f - theta) and ``distance_from_exit`` (theta + theta_r) may be passed when known
    more accurately than the difference of two angles (quadrature nodes close to an end of the contact).
    """
    expand = lambda a: a[..., None]  # noqa: E731 - batch value against the angles axis
    entry, exit_angle, kappa = expand(state.entry_angle), expand(state.exit_angle), expand(state.kappa)
    if distance_to_entry is None:
        distance_to_entry = entry - angle
    if distance_from_exit is None:
        distance_from_exit = angle + exit_angle
    radius = wheel.radius
    inside = (distance_to_entry >= 0.0) & (distance_from_exit >= 0.0)

    # cos a - cos b = 2 sin((b + a)/2) sin((b - a)/2): no cancellation next to the ends of the contact.
    depth_front = 2.0 * radius * np.sin(0.5 * (entry + angle)) * np.sin(0.5 * distance_to_entry)
    gap_rear = 2.0 * radius * np.sin(0.5 * distance_from_exit) * np.sin(0.5 * (exit_angle - angle))
    front = angle >= 0.0
    pressure_front = laws.pressure_loading(depth_front, soil.loading_modulus(wheel.width), soil.n)
    pressure_rear = laws.pressure_unloading(gap_rear, soil.unloading_modulus(wheel.width), soil.n_unload)
    pressure = np.where(inside, np.where(front, pressure_front, pressure_rear), 0.0)
    if soil.damping > 0.0:  # SCM's viscous term (eq S3): the rim sinks into the soil at V tan(theta)
        pressure = laws.damped_pressure(pressure, soil.damping, state.speed * np.tan(angle))

    chord = 2.0 * np.cos(0.5 * (entry + angle)) * np.sin(0.5 * distance_to_entry)  # sin theta_f - sin theta
    slippage = radius * (distance_to_entry - kappa * chord)  # eq 10 / eq 13
    rising = angle >= expand(state.peak_angle)
    slippage_peak = np.where(rising, slippage, expand(state.slippage_peak))
    strength = laws.shear_strength(pressure, soil.cohesion, soil.friction)
    shear = laws.shear_stress_for(soil.law)(slippage, slippage_peak, strength, soil.shear_rate)
    shear = np.where(inside, shear, 0.0)
    return Stresses(angle=angle, pressure=pressure, shear=shear, slippage=np.where(inside, slippage, 0.0))


def integrate(state: ContactState, soil: Soil, wheel: Wheel, rule: Rule = DEFAULT_RULE) -> ContactIntegrals:
    """Integrate the contact stresses piecewise between the branch points of the laws."""
    lower = -state.exit_angle
    if np.any(state.kappa > 1.0):
        peak = np.where(state.kappa > 1.0, state.peak_angle, 0.0)
        points = [lower, np.clip(state.reverse_angle, lower, peak), np.zeros_like(lower), peak, state.entry_angle]
        breaks = np.sort(np.stack(points, -1), axis=-1)
    else:  # driving only: the shear stays in traction, the laws change branch at theta = 0 alone
        breaks = np.stack([lower, np.zeros_like(lower), state.entry_angle], -1)
    start, end = breaks[..., :-1, None], breaks[..., 1:, None]  # (..., segment, 1)
    span = end - start
    angle = start + span * rule.from_left
    distance_to_entry = (state.entry_angle[..., None, None] - end) + span * rule.from_right
    distance_from_exit = (start - lower[..., None, None]) + span * rule.from_left
    weight = span * rule.weight

    flat = lambda a: a.reshape(a.shape[:-2] + (a.shape[-2] * a.shape[-1],))  # noqa: E731 - (segment, node) -> angles
    # (an explicit length, not -1: an empty batch must reshape too)
    angle, weight = flat(angle), flat(weight)
    stress = stresses_at(
        angle, state, soil, wheel, distance_to_entry=flat(distance_to_entry), distance_from_exit=flat(distance_from_exit)
    )
    scale = wheel.width * wheel.radius
    cos, sin = np.cos(angle), np.sin(angle)
    return ContactIntegrals(
        normal_vertical=scale * np.sum(weight * stress.pressure * cos, axis=-1),
        normal_horizontal=scale * np.sum(weight * stress.pressure * sin, axis=-1),
        normal_moment=scale * np.sum(weight * stress.pressure * cos * sin, axis=-1),
        torque=scale * wheel.radius * np.sum(weight * stress.shear, axis=-1),
        shear_vertical=scale * np.sum(weight * stress.shear * sin, axis=-1),
    )
