"""Names and units for the report's tables: from the unit suffix of a summary key (``steady_effective_effort_N``) or
from the quantity a sweep column holds (``effort``, ``slope``). Values stay SI, as terrasim writes them."""

from __future__ import annotations

# summary.json's keys end in their unit (outputs.summarise)
SUFFIXES = (("_m3", "m³"), ("_Nm", "N m"), ("_Pa", "Pa"), ("_rad", "rad"), ("_m", "m"), ("_N", "N"), ("_s", "s"))

# a sweep's outputs (sweep/spec.py VEHICLE_OUTPUTS, WHEEL_OUTPUTS), axes and derived columns
SWEEP_UNITS = {
    "effort": "N", "effort_front": "N", "effort_rear": "N", "front_load": "N", "rear_load": "N",
    "driving_force": "N", "compaction_resistance": "N", "effective_force": "N", "max_tractive_effort_N": "N",
    "sinkage": "m", "sinkage_static": "m", "sinkage_front": "m", "sinkage_rear": "m", "total_sinkage": "m",
    "recovery": "m", "pull_height": "m", "cell_size": "m",
    "torque": "N m", "torque_front": "N m", "torque_rear": "N m",
    "inclination": "rad", "entry_angle": "rad", "slope": "rad", "beta_max": "rad",
    "load": "N", "weight": "N",
    "eccentricity": "-", "e_opt": "-", "slip": "-", "slip_front": "-", "slip_rear": "-", "slip_at_max": "-",
    "samples": "-",
    # soil constants (analytic/soil.py Soil)
    "soil.k_c": "N m^-(n+1)", "soil.k_phi": "N m^-(n+2)", "soil.n": "-", "soil.k_c_unload": "N m^-(n'+1)",
    "soil.k_phi_unload": "N m^-(n'+2)", "soil.n_unload": "-", "soil.cohesion": "Pa", "soil.friction": "-",
    "soil.shear_rate": "1/m", "soil.slip_sinkage_coefficient": "m^(1-c2) Pa^-c1",
    "soil.slip_sinkage_pressure_exponent": "-", "soil.slip_sinkage_slippage_exponent": "-", "soil.damping": "Pa s/m",
}


def summary_label(key: str) -> str:
    """``steady_effective_effort_N`` -> ``steady effective effort (N)``; a key without a unit suffix as words."""
    for suffix, unit in SUFFIXES:
        if key.endswith(suffix):
            return f"{key[:-len(suffix)].replace('_', ' ')} ({unit})"
    return key.replace("_", " ")


def sweep_header(column: str) -> str:
    """A sweep column with its unit: ``effort (N)``, ``max_tractive_effort (N)``; text columns as they are."""
    unit = SWEEP_UNITS.get(column)
    name = column.removesuffix("_N") if column.endswith("_N") else column
    return f"{name} ({unit})" if unit else name
