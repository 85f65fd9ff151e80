"""Quasi-static equilibrium of the two-axle vehicle on a slope (eqs 1-9, 20-26, 27-32), over any wheel model.

Unknown: the front axle load W_f. Given W_f, the rear axle carries W_r = W cos(beta) - W_f (eqs 8, 25, 32); each
axle is solved by the wheel model (driven or braked at the commanded slip, or towed at Q = 0), which gives the
sinkages, recoveries and forces; the inclination theta_t follows from eq 1 and the effective efforts from eqs 5-7
(22-24, 29-31). The moment balance about the rear axle (eq 9, or eq 26 for RWD/RWB) is then one residual in W_f,
solved by a bracketing root finder on (0, W cos(beta)). No sign change there means an axle would need a negative
load: the state is reported as ``lift-off``, with which axle, instead of a number.

All inputs broadcast: one call solves a whole array of slopes, slips, eccentricities and pull heights.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import elementwise

from terrasim.analytic.wheel import STATUS_OK as WHEEL_STATUS_OK  # the "solved" status of every wheel model
from terrasim.errors import InputError
from terrasim.vehicle.geometry import ECCENTRICITY_RANGE, STABLE_ECCENTRICITY, Layout, Vehicle
from terrasim.vehicle.wheel_model import WheelModel

STATUS_OK = "ok"
STATUS_LIFT_OFF = "lift-off"
STATUS_IMMOBILISED = "immobilised"
STATUS_NO_EQUILIBRIUM = "no-equilibrium"
STATUS_UNSTABLE = "unstable"

# The bracket on W_f stays this fraction of W cos(beta) away from either axle carrying nothing (an axle with less
# than 0.1 % of W counts as lifted off: a grid wheel cannot resolve the millimetre-fraction sinkage of such a load);
# W_f is converged to 1e-12 of W (the moment residual then sits near 1e-12 of W D, far below the 1e-8 asked for).
LOAD_MARGIN = 1e-3
INCLINATION_SOURCES = ("sinkages", "axles")
RESOLVED_LOAD_MARGINS = (1e-2, 5e-2)  # inner bracket ends tried where a grid wheel cannot resolve LOAD_MARGIN
WHEEL_REASONS = {  # a wheel model's status -> words for the vehicle's reason
    "sinkage-exceeds-radius": "sinks beyond its radius",
    "rebound-exceeds-sinkage": "the soil's unloading curve rebounds more than it sank (outside the soil model)",
    "no-convergence": "its sinkage did not converge",
    "no-towed-equilibrium": "no skid gives Q = 0 (towed)",
    "contact-unresolved": "its contact is too short for the grid (refine terrain.cell_size)",
}
LOAD_RELATIVE_TOLERANCE = 1e-12


@dataclasses.dataclass(frozen=True)
class VehicleState:
    """The vehicle in equilibrium at each point of the batch, SI; axle quantities are per axle (N_w wheels).

    Attributes:
        slope: beta [rad] (> 0 uphill driving, < 0 downhill braking).
        slip: commanded slip of the powered axles (driving > 0, braking skid < 0) [-].
        eccentricity: e [-]; pull_height: H [m].
        front_load, rear_load: W_f, W_r, axle loads normal to the terrain [N].
        inclination: theta_t (eq 1) [rad].
        sinkage_front, sinkage_rear: s_f, s_r [m]; recovery_front, recovery_rear: u_f, u_r [m].
        total_sinkage: s = s_f - u_f + s_r - u_r (eq 2), the rut depth [m].
        slip_front, slip_rear: the slip each axle runs at (the towed skid on a towed axle) [-].
        torque_front, torque_rear: Q_f, Q_r per axle [N m].
        driving_force_front, driving_force_rear: Q/R per axle [N].
        resistance_front, resistance_rear: compaction resistance L per axle [N].
        effort_front, effort_rear: T_f, T_r (eqs 5, 6 / 22, 23 / 29, 30) [N].
        effort: T_D (driving) or T_B (braking), eqs 7, 24, 31 [N].
        moment_residual: residual of eq 9 (26) over W D [-].
        status: ``ok``, ``lift-off``, ``immobilised``, ``unstable`` or ``no-equilibrium``; reason: words for a person.
        wheel_front, wheel_rear: the wheel models' solutions at the equilibrium (per wheel), for callers that need
            more than the table (the traverse writes the rut from them).
    """

    layout: Layout
    slope: np.ndarray
    slip: np.ndarray
    eccentricity: np.ndarray
    pull_height: np.ndarray
    front_load: np.ndarray
    rear_load: np.ndarray
    inclination: np.ndarray
    sinkage_front: np.ndarray
    sinkage_rear: np.ndarray
    recovery_front: np.ndarray
    recovery_rear: np.ndarray
    total_sinkage: np.ndarray
    slip_front: np.ndarray
    slip_rear: np.ndarray
    torque_front: np.ndarray
    torque_rear: np.ndarray
    driving_force_front: np.ndarray
    driving_force_rear: np.ndarray
    resistance_front: np.ndarray
    resistance_rear: np.ndarray
    effort_front: np.ndarray
    effort_rear: np.ndarray
    effort: np.ndarray
    moment_residual: np.ndarray
    status: np.ndarray
    reason: np.ndarray
    wheel_front: object = None
    wheel_rear: object = None

    @property
    def ok(self) -> np.ndarray:
        return self.status == STATUS_OK

    @property
    def verdict(self) -> np.ndarray:
        """Driving: ``climbs`` (T_D >= 0) or ``cannot-climb``; braking: ``holds`` (T_B <= 0) or ``slides`` (the brakes
        cannot hold the vehicle's own weight on the slope); empty where there is no equilibrium."""
        return np.where(self.ok, effort_verdict(self.effort, self.layout.braking), "")


class _Evaluation:
    """Everything eqs 1-9 give for trial front axle loads (arrays of the active batch points)."""

    def __init__(self, solver: "VehicleSolver", front_load, slope, slip, eccentricity, pull_height, terrain_rise,
                 wheels=None):
        """``wheels``: (front, rear) wheel solutions to combine instead of solving them (the sensitivities vary
        their fields one at a time)."""
        vehicle, layout = solver.vehicle, solver.layout
        per_axle = vehicle.wheels_per_axle
        self.front_load = front_load
        self.rear_load = vehicle.weight * np.cos(slope) - front_load  # eqs 8, 25, 32
        if wheels is not None:
            self.front, self.rear = wheels
        else:
            if layout.front_powered:
                self.front = solver.front_model.solve(front_load / per_axle, slip)
            else:
                self.front = solver.front_model.solve_towed(front_load / per_axle)
            if layout.rear_powered:
                self.rear = solver.rear_model.solve(self.rear_load / per_axle, slip, upstream=self.front)
            else:
                self.rear = solver.rear_model.solve_towed(self.rear_load / per_axle, upstream=self.front)
        self._combine(solver, front_load, slope, eccentricity, pull_height, terrain_rise)

    def _combine(self, solver, front_load, slope, eccentricity, pull_height, terrain_rise):
        """Eqs 1-9 (20-26, 27-32) from the two wheel solutions."""
        vehicle = solver.vehicle
        wheels = vehicle.wheels_per_axle
        front, rear = self.front, self.rear
        radius_front, radius_rear = vehicle.front_wheel.radius, vehicle.rear_wheel.radius
        wheelbase = vehicle.wheelbase

        if solver.inclination_from == "axles":
            # both wheels on one grid: their axles where they stand (the whole sinkage s = s0 + s_s below the
            # static balance's axle), which is eq 1 when the rear runs in the rut the front leaves now
            rise = (_whole_axle(front) - _whole_axle(rear)) / wheelbase
        else:
            # eq 1: front axle at R_f - s_f above the original surface, rear at R_r - (s_f - u_f + s_r);
            # docs/model.md §6.2. terrain_rise (0 on a plane) is how much higher the undeformed surface is under the
            # front wheel than under the rear: a bump or a change of slope pitches the vehicle too.
            rise = (radius_front - front.recovery + rear.sinkage - radius_rear + terrain_rise) / wheelbase
        self.inclination = np.arcsin(np.clip(rise, -1.0, 1.0))
        self.total_sinkage = front.sinkage - front.recovery + rear.sinkage - rear.recovery  # eq 2

        self.effort_front = wheels * front.effective_force - front_load * np.tan(slope)  # eqs 5, 22, 29
        self.effort_rear = wheels * rear.effective_force - self.rear_load * np.tan(slope)  # eqs 6, 23, 30
        self.effort = self.effort_front + self.effort_rear  # eqs 7, 24, 31
        # eq 9 (4WD, FWD) uses T_f in the moment of the front axle force; eq 26 (RWD) uses -L_fcb.
        parallel_front = -wheels * front.compaction_resistance if solver.layout.value[0] == "R" else self.effort_front

        moment = axle_moment(vehicle, front_load, parallel_front, self.effort, self.inclination, slope, eccentricity,
                             pull_height)
        wheels_ok = (front.status == WHEEL_STATUS_OK) & (rear.status == WHEEL_STATUS_OK)
        self.moment_residual = np.where(wheels_ok, moment, np.nan)
        self.wheels_ok = wheels_ok


def effort_verdict(effort, braking: bool):
    """Driving: ``climbs`` (T_D >= 0) or ``cannot-climb``; braking: ``holds`` (T_B <= 0) or ``slides``."""
    return np.where(np.asarray(effort) <= 0.0, "holds", "slides") if braking else \
        np.where(np.asarray(effort) >= 0.0, "climbs", "cannot-climb")


def axle_moment(vehicle: Vehicle, front_load, parallel_front, effort, theta, slope, eccentricity, pull_height):
    """The moments about the rear axle's contact [N m] (eq 9; eq 26 where ``parallel_front`` is the towed front's
    -L_fcb instead of its effort T_f): zero where W_f balances the vehicle at inclination ``theta`` with total
    effort ``effort`` (T_D) at the hitch."""
    wheelbase, weight = vehicle.wheelbase, vehicle.weight
    lever = 0.5 * wheelbase - (eccentricity * wheelbase + vehicle.cg_height * np.tan(theta))
    return (front_load * wheelbase * np.cos(theta)
            - parallel_front * wheelbase * np.sin(theta)
            - weight * np.cos(slope) * lever * np.cos(theta)
            + pull_height * effort * np.cos(theta)
            - (vehicle.pull_offset - 0.5 * wheelbase) * effort * np.sin(theta)
            + weight * np.sin(slope) * (vehicle.cg_height / np.cos(theta) + lever * np.sin(theta)))  # eq 9 / eq 26


def _whole_axle(solution) -> np.ndarray:
    """A grid wheel's axle height [m] in its grid's frame, the slip sinkage included (the static balance's axle
    stands a slip sinkage higher)."""
    return solution.axle_height - solution.sinkage_slip


class VehicleSolver:
    """The vehicle of one layout over a front and a rear wheel model: ``solve(slope [rad], slip [-], ...)`` gives its
    equilibrium (eqs 1-9), the axle loads [N], sinkages [m], torques [N m] and the effective effort T [N].

    Args:
        vehicle: dimensions (Table 2).
        layout: 4WD/RWD/FWD or 4WB/RWB/FWB.
        front_model, rear_model: wheel models of one front and one rear wheel (the rear on the rear soil).
        inclination_from: how theta_t is found: ``"sinkages"``, eq 1 (the rear runs in the rut the front leaves
            now: the paper's steady state); ``"axles"``, from the two axle heights of wheels on one grid (a
            traverse, where the rear meets a rut the front left a wheelbase earlier, on other soil or ground).
    """

    def __init__(self, vehicle: Vehicle, layout: Layout, front_model: WheelModel, rear_model: WheelModel,
                 inclination_from: str = "sinkages"):
        if inclination_from not in INCLINATION_SOURCES:
            raise InputError("inclination_from", inclination_from, "one of " + ", ".join(INCLINATION_SOURCES))
        self.vehicle, self.layout = vehicle, Layout(layout)
        self.front_model, self.rear_model = front_model, rear_model
        self.inclination_from = inclination_from

    def solve(self, slope, slip, eccentricity=None, pull_height=None, *, require_stable: bool = False,
              terrain_rise=0.0, front_load_hint=None) -> VehicleState:
        """Equilibrium at each broadcast (slope [rad], slip, eccentricity, pull height [m], terrain rise [m]).

        With ``require_stable`` an eccentricity outside the stability range [-1/6, 1/6] gives status ``unstable``.
        ``front_load_hint`` [N] (a traverse's previous step) narrows the first bracket to +-1 % around it; where that
        bracket holds no sign change the solve falls back to the whole range, lift-off checks included.
        """
        vehicle = self.vehicle
        eccentricity = vehicle.eccentricity if eccentricity is None else eccentricity
        pull_height = vehicle.pull_height if pull_height is None else pull_height
        hint = np.nan if front_load_hint is None else front_load_hint
        slope, slip, eccentricity, pull_height, terrain_rise, hint = (
            np.array(a, dtype=float) for a in np.broadcast_arrays(slope, slip, eccentricity, pull_height, terrain_rise,
                                                                  hint)
        )
        self._validate(slope, slip, eccentricity, pull_height)
        shape = slope.shape
        slope, slip, eccentricity, pull_height, terrain_rise, hint = (
            a.reshape(-1) for a in (slope, slip, eccentricity, pull_height, terrain_rise, hint))
        axle_total = vehicle.weight * np.cos(slope)
        low, high = LOAD_MARGIN * axle_total, (1.0 - LOAD_MARGIN) * axle_total
        residual = lambda load, *params: _Evaluation(self, load, *params).moment_residual  # noqa: E731
        params = (slope, slip, eccentricity, pull_height, terrain_rise)
        status = np.full(slope.shape, STATUS_OK, dtype=object)
        reason = np.full(slope.shape, "", dtype=object)

        narrow = np.zeros(slope.shape, dtype=bool)
        if np.any(np.isfinite(hint)):
            near_low = np.clip(hint * 0.99, low, high)
            near_high = np.clip(hint * 1.01, low, high)
            hinted = np.isfinite(hint)
            at_low, at_high = np.full(slope.shape, np.nan), np.full(slope.shape, np.nan)
            at_low[hinted] = residual(near_low[hinted], *(p[hinted] for p in params))
            at_high[hinted] = residual(near_high[hinted], *(p[hinted] for p in params))
            narrow = hinted & (at_low < 0.0) & (at_high > 0.0)
            low, high = np.where(narrow, near_low, low), np.where(narrow, near_high, high)
        full = ~narrow
        if np.any(full):
            index = np.flatnonzero(full)
            args = [p[index] for p in params]
            low_full, high_full = low[index], high[index]
            at_low, at_high = residual(low_full, *args), residual(high_full, *args)
            # A grid wheel cannot resolve the sinkage of 0.1 % of W ("contact-unresolved"): the lift-off check then
            # moves inward, to the lightest axle load it resolves (an axle lighter than that counts as lifting off).
            for margin in RESOLVED_LOAD_MARGINS:
                for ends, values, fraction in ((low_full, at_low, margin), (high_full, at_high, 1.0 - margin)):
                    retry = ~np.isfinite(values)
                    if np.any(retry):
                        retry[retry] = self._unresolved(ends[retry], *(a[retry] for a in args))
                    if np.any(retry):
                        ends[retry] = fraction * axle_total[index][retry]
                        values[retry] = residual(ends[retry], *(a[retry] for a in args))
            low[index], high[index] = low_full, high_full
            checks = status[full]
            words = reason[full]
            immobilised = ~np.isfinite(at_low) | ~np.isfinite(at_high)
            front_lifts = ~immobilised & (at_low > 0.0)
            rear_lifts = ~immobilised & (at_high < 0.0)
            checks[immobilised] = STATUS_IMMOBILISED
            if np.any(immobilised):
                words[immobilised] = self._why_no_wheel_solution(high_full[immobilised], low_full[immobilised],
                                                                 *(a[immobilised] for a in args))
            checks[front_lifts], words[front_lifts] = STATUS_LIFT_OFF, "front axle lifts off (W_f <= 0)"
            checks[rear_lifts], words[rear_lifts] = STATUS_LIFT_OFF, "rear axle lifts off (W_r <= 0)"
            status[full], reason[full] = checks, words
        if require_stable:
            unstable = np.abs(eccentricity) > STABLE_ECCENTRICITY + 1e-12
            status[unstable] = STATUS_UNSTABLE
            reason[unstable] = "eccentricity outside the stability range [-1/6, 1/6]"

        front_load = np.full(slope.shape, np.nan)
        bracketed = status == STATUS_OK
        if np.any(bracketed):
            # No point converging W_f beyond what the wheel models resolve (float32 grids: ~1e-7).
            precision = max(LOAD_RELATIVE_TOLERANCE, getattr(self.front_model, "precision", 0.0),
                            getattr(self.rear_model, "precision", 0.0))
            root = elementwise.find_root(
                residual,
                (low[bracketed], high[bracketed]),
                args=tuple(p[bracketed] for p in params),
                tolerances={"xrtol": precision, "xatol": precision * vehicle.weight},
            )
            solved = np.where(root.success, root.x, np.nan)
            front_load[bracketed] = solved
            failed = status[bracketed]
            failed[~root.success] = STATUS_NO_EQUILIBRIUM
            status[bracketed] = failed
            words = reason[bracketed]
            words[~root.success] = "moment balance (eq 9) did not converge"
            reason[bracketed] = words
        good = status == STATUS_OK
        trial = np.where(good, front_load, 0.5 * axle_total)
        final = _Evaluation(self, trial, *params)
        return self._state(final, good, params, status, reason, shape)

    def _unresolved(self, front_load, *params) -> np.ndarray:
        """Where a wheel at this front axle load is too lightly loaded for its grid to resolve."""
        trial = _Evaluation(self, front_load, *params)
        return np.any([np.asarray(w.status, dtype=object).reshape(-1) == "contact-unresolved"
                       for w in (trial.front, trial.rear)], axis=0)

    def _why_no_wheel_solution(self, most_front, least_front, *params) -> np.ndarray:
        """Words for points where a wheel has no solution at an end of the load bracket: which wheel, and why."""
        words = np.full(np.shape(most_front), "a wheel cannot carry its load", dtype=object)
        for front_load in (least_front, most_front):  # the front-heaviest case last: it names the usual culprit
            trial = _Evaluation(self, front_load, *params)
            for name, solution in (("front", trial.front), ("rear", trial.rear)):
                status = np.asarray(solution.status, dtype=object).reshape(-1)
                failed = status != WHEEL_STATUS_OK
                words[failed] = [f"{name} wheel: {WHEEL_REASONS.get(s, s)}" for s in status[failed]]
        return words

    def _validate(self, slope, slip, eccentricity, pull_height) -> None:
        """Reject inputs outside the model's domain, naming the first offending value."""
        checks = [
            ("slope", slope, np.abs(slope) < 0.5 * np.pi, "a slope angle in (-pi/2, pi/2) rad"),
            ("eccentricity", eccentricity, (eccentricity >= ECCENTRICITY_RANGE[0]) & (eccentricity <= ECCENTRICITY_RANGE[1]),
             "an eccentricity in [-0.3, 0.3] (Table 2)"),
            ("pull_height", pull_height, (pull_height >= 0.0) & (pull_height <= 10.0 * self.vehicle.wheelbase),
             "a height of application >= 0 m"),
        ]
        if self.layout.braking:
            checks.append(("slip", slip, (slip <= 0.0) & (slip > -1.0), f"a braking skid in (-1, 0] for {self.layout.value}"))
        else:
            checks.append(("slip", slip, (slip >= 0.0) & (slip < 1.0), f"a driving slip in [0, 1) for {self.layout.value}"))
        for field, values, ok, accepted in checks:
            bad = ~(np.isfinite(values) & ok)
            if np.any(bad):
                raise InputError(field, float(values[bad].flat[0]), accepted)

    def _state(self, final: _Evaluation, good, params, status, reason, shape) -> VehicleState:
        vehicle, wheels = self.vehicle, self.vehicle.wheels_per_axle
        slope, slip, eccentricity, pull_height, _ = params
        front, rear = final.front, final.rear

        def out(values):
            return np.where(good, values, np.nan).reshape(shape)

        return VehicleState(
            layout=self.layout,
            slope=slope.reshape(shape),
            slip=slip.reshape(shape),
            eccentricity=eccentricity.reshape(shape),
            pull_height=pull_height.reshape(shape),
            front_load=out(final.front_load),
            rear_load=out(final.rear_load),
            inclination=out(final.inclination),
            sinkage_front=out(front.sinkage),
            sinkage_rear=out(rear.sinkage),
            recovery_front=out(front.recovery),
            recovery_rear=out(rear.recovery),
            total_sinkage=out(final.total_sinkage),
            slip_front=out(front.slip),
            slip_rear=out(rear.slip),
            torque_front=out(wheels * front.torque),
            torque_rear=out(wheels * rear.torque),
            driving_force_front=out(wheels * front.driving_force),
            driving_force_rear=out(wheels * rear.driving_force),
            resistance_front=out(wheels * front.compaction_resistance),
            resistance_rear=out(wheels * rear.compaction_resistance),
            effort_front=out(final.effort_front),
            effort_rear=out(final.effort_rear),
            effort=out(final.effort),
            moment_residual=out(final.moment_residual / (vehicle.weight * vehicle.wheelbase)),
            status=status.reshape(shape),
            reason=reason.reshape(shape),
            wheel_front=front,
            wheel_rear=rear,
        )
