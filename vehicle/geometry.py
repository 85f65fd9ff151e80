"""The two-axle vehicle of Muro (1997), Table 2 and Figs 1-6, in SI.

Frame and signs (docs/model.md §6.1): x along the terrain in the direction of travel; theta_t, the inclination of the
axle line Of-Or to the terrain, positive nose up. G sits (D/2 - e D) ahead of the rear axle and h_g above the axle
line, so e > 0 moves G rearward; level and without pull the front axle carries W (1/2 - e). F, where the effective
tractive or braking effort T acts, is L behind the central axis and H above the axle line.
"""

from __future__ import annotations

import dataclasses
import enum

from terrasim.analytic.soil import Wheel
from terrasim.errors import InputError, check_range

ECCENTRICITY_RANGE = (-0.30, 0.30)  # Table 2
STABLE_ECCENTRICITY = 1.0 / 6.0  # the middle third of the wheel base: each axle keeps >= W/3 on the level


class Layout(str, enum.Enum):
    """Drive and brake layouts: which axles are driven (braked); the others roll towed (pure rolling)."""

    FOUR_WHEEL_DRIVE = "4WD"
    REAR_WHEEL_DRIVE = "RWD"
    FRONT_WHEEL_DRIVE = "FWD"
    FOUR_WHEEL_BRAKE = "4WB"
    REAR_WHEEL_BRAKE = "RWB"
    FRONT_WHEEL_BRAKE = "FWB"

    @property
    def braking(self) -> bool:
        return self.value.endswith("B")

    @property
    def front_powered(self) -> bool:
        """The front axle is driven (braked); otherwise it is towed."""
        return self.value[0] in "4F"

    @property
    def rear_powered(self) -> bool:
        return self.value[0] in "4R"

    @property
    def equations(self) -> str:
        """The paper's equations for this layout."""
        return {"4": "eqs 1-9", "R": "eqs 1-2, 20-26", "F": "eqs 1-2, 27-32 and 9"}[self.value[0]]

    @classmethod
    def parse(cls, text: str, field: str = "layout") -> "Layout":
        for layout in cls:
            if layout.value.lower() == str(text).lower():
                return layout
        raise InputError(field, text, "one of " + ", ".join(layout.value for layout in cls))


DRIVING_LAYOUTS = (Layout.FOUR_WHEEL_DRIVE, Layout.REAR_WHEEL_DRIVE, Layout.FRONT_WHEEL_DRIVE)
BRAKING_LAYOUTS = (Layout.FOUR_WHEEL_BRAKE, Layout.REAR_WHEEL_BRAKE, Layout.FRONT_WHEEL_BRAKE)


@dataclasses.dataclass(frozen=True)
class Vehicle:
    """A two-axle vehicle (Table 2), SI.

    Attributes:
        name: for reports.
        weight: W [N].
        wheelbase: D, front to rear axle [m].
        wheels_per_axle: wheels side by side on each axle (2 in the paper).
        eccentricity: e [-]; e D is the offset of G from the central axis, positive rearward.
        cg_height: h_g, height of G above the axle line [m].
        pull_offset: L, distance of F behind the central axis [m].
        pull_height: H, height of F above the axle line [m].
        speed: V, vehicle speed (peripheral speed of the rear wheel in Table 2) [m/s].
        front_wheel: radius and width of each front wheel.
        rear_wheel: radius and width of each rear wheel.
    """

    name: str
    weight: float
    wheelbase: float
    wheels_per_axle: int
    eccentricity: float
    cg_height: float
    pull_offset: float
    pull_height: float
    speed: float
    front_wheel: Wheel
    rear_wheel: Wheel

    def __post_init__(self):
        check_range("vehicle.weight", self.weight, low=0.0, low_open=True)
        check_range("vehicle.wheelbase", self.wheelbase, low=0.0, low_open=True)
        if not isinstance(self.wheels_per_axle, int) or not 1 <= self.wheels_per_axle <= 8:
            raise InputError("vehicle.wheels_per_axle", self.wheels_per_axle, "an integer in [1, 8]")
        check_range("vehicle.eccentricity", self.eccentricity, low=ECCENTRICITY_RANGE[0], high=ECCENTRICITY_RANGE[1])
        check_range("vehicle.cg_height", self.cg_height, low=0.0)
        check_range("vehicle.pull_offset", self.pull_offset, low=-10.0 * self.wheelbase, high=10.0 * self.wheelbase)
        check_range("vehicle.pull_height", self.pull_height, low=0.0, high=10.0 * self.wheelbase)
        check_range("vehicle.speed", self.speed, low=0.0, low_open=True)

    def replace(self, **changes) -> "Vehicle":
        """A copy with some dimensions changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @property
    def eccentricity_offset(self) -> float:
        """e D [m]."""
        return self.eccentricity * self.wheelbase

    @property
    def line_pressure(self) -> float:
        """W / (2 N_w B_f): the average load per unit width of a front wheel [N/m] (Table 2: 14.7 kN/m)."""
        return self.weight / (2 * self.wheels_per_axle * self.front_wheel.width)
