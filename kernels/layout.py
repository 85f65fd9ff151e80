"""Column layouts of the small tables the kernels read and write, defined once for every backend.

Kernels take a few 2-D/3-D float tables instead of long argument lists: the soil table (one row per soil type), the
wheel table (one row per world) and the contribution vector each cell returns. The names here are the only place
the column numbers live.
"""

from __future__ import annotations

import numpy as np

# Soil table: (model worlds or 1, soil count, SOIL_COLUMNS); SI values of terrasim.analytic.Soil.
SOIL_FIELDS = (
    "k_c", "k_phi", "n", "k_c_unload", "k_phi_unload", "n_unload", "cohesion", "friction", "shear_rate",
    "slip_sinkage_coefficient", "slip_sinkage_pressure_exponent", "slip_sinkage_slippage_exponent",
    "law",  # 0 Muro, 1 SCM (the index in terrasim.analytic.soil.LAWS)
    "damping",
)
SOIL_K_C, SOIL_K_PHI, SOIL_N, SOIL_K_C_UNLOAD, SOIL_K_PHI_UNLOAD, SOIL_N_UNLOAD, SOIL_COHESION, SOIL_FRICTION, \
    SOIL_SHEAR_RATE, SOIL_C0, SOIL_C1, SOIL_C2, SOIL_LAW, SOIL_DAMPING = range(len(SOIL_FIELDS))
SOIL_COLUMNS = len(SOIL_FIELDS)

# Wheel table: (worlds, WHEEL_COLUMNS). Positions are relative to the corner of the wheel's window (cell (j0, i0)),
# so float32 keeps sub-micrometre precision however large the terrain.
# slip_sinkage is 1 where the soil update applies the slip-sinkage law, 0 where the wheel model switches it off.
# rut_from, rut_to: the soil update writes only cells whose centre lies in [rut_from, rut_to) along x (same origin
# as offset_x): the stretch bottom dead centre passed over in this step.
# bekker_width: Bekker's b in k_c / b + k_phi, the wheel width (Muro, SCM "fixed") or the contact patch's 2A/P (SCM
# "patch"); speed: the travel speed V [m/s], for SCM's damping (the rim sinks into a column at V tan(theta)).
WHEEL_FIELDS = ("offset_x", "offset_y", "axle_height", "radius", "width", "kappa", "slip_sinkage", "rut_from", "rut_to",
                "bekker_width", "speed")
WHEEL_OFFSET_X, WHEEL_OFFSET_Y, WHEEL_AXLE_HEIGHT, WHEEL_RADIUS, WHEEL_WIDTH, WHEEL_KAPPA, WHEEL_SLIP_SINKAGE, \
    WHEEL_RUT_FROM, WHEEL_RUT_TO, WHEEL_BEKKER_WIDTH, WHEEL_SPEED = range(len(WHEEL_FIELDS))
WHEEL_COLUMNS = len(WHEEL_FIELDS)

# What a cell kernel works out once per world (per thread: a thread's cells are all of one world), not per cell:
# the row each broadcast array gives world w (``w % rows``: 0 where all worlds share one), and the window's corner.
WORLD_FIELDS = ("model_row", "soil_index_row", "soil_table_row", "state_row", "out_row", "corner_x", "corner_y")
WORLD_MODEL, WORLD_SOIL_INDEX, WORLD_SOIL_TABLE, WORLD_STATE, WORLD_OUT, WORLD_CORNER_X, WORLD_CORNER_Y = \
    range(len(WORLD_FIELDS))
WORLD_COUNT = len(WORLD_FIELDS)

# What a cell kernel reads and works out once per cell and shares between the contact guard, the stress evaluation
# and the soil update (``wheel_contact.cell_column``): the column's state, its soil's constants (k and k_u at the
# wheel's Bekker width) and the yield pressure and rebound of the two memories a rim meets there.
COLUMN_FIELDS = (
    "ground", "displaced", "reference", "memory", "surface", "cover", "centre_ahead", "bottom_depth", "memory_rear",
    "modulus", "exponent", "unloading_modulus", "unloading_exponent", "yield_front", "yield_rear", "rebound_front",
    "rebound_rear", "cohesion", "friction", "shear_rate", "law", "damping", "slip_coefficient",
    "slip_pressure_exponent", "slip_slippage_exponent",
)
COLUMN_GROUND, COLUMN_DISPLACED, COLUMN_REFERENCE, COLUMN_MEMORY, COLUMN_SURFACE, COLUMN_COVER, COLUMN_CENTRE_AHEAD, \
    COLUMN_BOTTOM_DEPTH, COLUMN_MEMORY_REAR, COLUMN_MODULUS, COLUMN_EXPONENT, COLUMN_UNLOADING_MODULUS, \
    COLUMN_UNLOADING_EXPONENT, COLUMN_YIELD_FRONT, COLUMN_YIELD_REAR, COLUMN_REBOUND_FRONT, COLUMN_REBOUND_REAR, \
    COLUMN_COHESION, COLUMN_FRICTION, COLUMN_SHEAR_RATE, COLUMN_LAW, COLUMN_DAMPING, COLUMN_SLIP_COEFFICIENT, \
    COLUMN_SLIP_PRESSURE_EXPONENT, COLUMN_SLIP_SLIPPAGE_EXPONENT = range(len(COLUMN_FIELDS))
COLUMN_COUNT = len(COLUMN_FIELDS)

# What a cell reads from the float grids for its column (``wheel_contact.cell_loads``, with its soil id), before any
# arithmetic: a shell may issue the next cell's loads before this cell's work.
LOAD_FIELDS = ("ground", "displaced", "memory", "surface")
LOAD_GROUND, LOAD_DISPLACED, LOAD_MEMORY, LOAD_SURFACE = range(len(LOAD_FIELDS))
LOAD_COUNT = len(LOAD_FIELDS)

# Bracket table of the on-device wheel solve: (worlds, BRACKET_COLUMNS), one row per world: the vertical load [N]
# and the axle heights [m] between which its balance changes sign (one upload and one download per solve).
BRACKET_FIELDS = ("load", "low", "high")
BRACKET_LOAD, BRACKET_LOW, BRACKET_HIGH = range(len(BRACKET_FIELDS))
BRACKET_COLUMNS = len(BRACKET_FIELDS)

# Contribution of one cell to its wheel's resultants: first the sums, then the maxima.
SUM_FIELDS = (
    "normal_vertical",  # sum sigma dA                    [N]
    "normal_moment",  # sum sigma sin(theta) dA            [N]
    "normal_horizontal",  # sum sigma tan(theta) dA          [N]
    "compaction_resistance",  # the same over theta >= 0      [N]
    "torque",  # sum tau R dA / cos(theta)                 [N m]
    "shear_vertical",  # sum tau tan(theta) dA               [N]
    "contact_area",  # area in contact                        [m^2]
)
MAX_FIELDS = (
    "pressure_max",  # largest normal stress               [Pa]
    "slippage_max",  # largest |j| in contact              [m]
    # the highest present surface among the cells in contact: the surface the wheel meets at its entry point, from
    # which its sinkage counts (a rut's surface for a wheel in a rut; untouched by the wheel's own rut behind it)
    "entry_surface",  # [m], NO_SURFACE where nothing touches
)
NO_SURFACE = -1e9
CONTRIBUTION_FIELDS = SUM_FIELDS + MAX_FIELDS
SUM_COUNT = len(SUM_FIELDS)
CONTRIBUTION_COUNT = len(CONTRIBUTION_FIELDS)


def soil_row(soil) -> np.ndarray:
    """One row of the soil table from a ``terrasim.analytic.Soil``."""
    from terrasim.analytic.soil import LAWS

    values = {name: getattr(soil, name) for name in SOIL_FIELDS if name != "law"}
    values["law"] = LAWS.index(soil.law)
    return np.array([values[name] for name in SOIL_FIELDS], dtype=float)
