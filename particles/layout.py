"""The column layouts of the small vectors and tables the particle kernels read: the step's constants, the sand's
constants, a rigid body's row, the momentum a body exchanged with the grid, and a body's record of one step.

Each is a tuple of names; the index constants below are what the physics reads (``step[STEP_DT]``).
"""

STEP_FIELDS = (
    "dt",                # time step [s]
    "cell_size",         # lattice spacing h [m]
    "origin_x", "origin_y", "origin_z",      # position of node (0, 0, 0) [m]
    "gravity_x", "gravity_y", "gravity_z",   # [m/s^2]
    "particle_mass",     # [kg], every particle the same
    "particle_volume",   # initial volume V0 [m^3]
    "damping",           # grid velocity damping rate [1/s] (0: none; the virtual soil tests' quasi-static loading)
    "wall_nodes",        # nodes of each face of the lattice that are bin wall (as a float)
    "friction_x_low", "friction_x_high", "friction_y_low", "friction_y_high", "friction_z_low", "friction_z_high",
    "mirror_y_low",      # 1: the y-low face is a mirror plane (eq. B3: a half bin by symmetry), 0: a wall
)
MATERIAL_FIELDS = (
    "shear_modulus",     # mu [Pa]
    "lame",              # lambda [Pa]
    "friction_slope",    # alpha: the cone ||dev tau|| + alpha tr(tau) <= apex (Kirchhoff stress)
    "apex",              # k [Pa]: the cone's cohesion term
    "dilatancy_slope",   # alpha_psi: the plastic flow's volumetric part per unit deviatoric flow
    "dilation_limit",    # the plastic log-volume the dilatancy may add (then the flow is isochoric: critical state)
)
BODY_FIELDS = (
    "shape",             # BODY_CYLINDER (axis along y) or BODY_BOX
    "centre_x", "centre_y", "centre_z",      # [m]
    "size_x", "size_y", "size_z",            # cylinder: radius, half width, unused; box: half extents [m]
    "velocity_x", "velocity_y", "velocity_z",  # [m/s]
    "omega",             # angular speed about +y [rad/s]
    "friction",          # Coulomb coefficient soil-body
    "mass",              # [kg]
    "load_x", "load_y", "load_z",            # external force on the body [N] (its weight included)
    "free_x", "free_y", "free_z",            # 1: the axis moves under the forces, 0: at the prescribed velocity
    "contact",           # 1: the body's boundary acts on the grid, 0: it passes through the soil
    "band",              # nodes closer than this outside the surface are held too [m]
    "free_spin",         # 1: omega turns under the soil's moment about y (a towed wheel), 0: prescribed
    "spin_inertia",      # moment of inertia about y where free_spin [kg m^2]
    "clearance",         # a particle centre closer than this to the surface (or inside) is moved out to it [m]
)
EXCHANGE_FIELDS = ("force_x", "force_y", "force_z", "torque_x", "torque_y", "torque_z")
RECORD_FIELDS = ("time", "centre_x", "centre_y", "centre_z", "velocity_x", "velocity_y", "velocity_z",
                 "force_x", "force_y", "force_z", "torque_x", "torque_y", "torque_z", "omega")

# A cylinder's rim, for the stresses along it: the nodes' forces on the rim face summed in RIM_BINS bins of the
# angle about the axle from the downward vertical, forward positive (theta in [-pi, pi)), each bin's normal
# (pressure, inward) and shear (against the rim's turning) parts.
RIM_BINS = 72
RIM_NORMAL, RIM_SHEAR = 0, 1

BODY_CYLINDER = 0.0
BODY_BOX = 1.0

STEP_COUNT = len(STEP_FIELDS)
MATERIAL_COUNT = len(MATERIAL_FIELDS)
BODY_COUNT = len(BODY_FIELDS)
EXCHANGE_COUNT = len(EXCHANGE_FIELDS)
RECORD_COUNT = len(RECORD_FIELDS)


# The columns the physics reads by name (checked against the tuples above at import).
STEP_DT, STEP_CELL_SIZE, STEP_ORIGIN_X, STEP_GRAVITY_X = 0, 1, 2, 5
STEP_PARTICLE_MASS, STEP_PARTICLE_VOLUME, STEP_DAMPING, STEP_WALL_NODES, STEP_FRICTION_X_LOW = 8, 9, 10, 11, 12
STEP_MIRROR_Y_LOW = 18
MATERIAL_SHEAR_MODULUS, MATERIAL_LAME, MATERIAL_FRICTION_SLOPE, MATERIAL_APEX = 0, 1, 2, 3
MATERIAL_DILATANCY_SLOPE, MATERIAL_DILATION_LIMIT = 4, 5
BODY_SHAPE, BODY_CENTRE_X, BODY_SIZE_X, BODY_VELOCITY_X, BODY_OMEGA, BODY_FRICTION = 0, 1, 4, 7, 10, 11
BODY_MASS, BODY_LOAD_X, BODY_FREE_X, BODY_CONTACT, BODY_BAND = 12, 13, 16, 19, 20
BODY_FREE_SPIN, BODY_SPIN_INERTIA, BODY_CLEARANCE = 21, 22, 23
EXCHANGE_FORCE_X, EXCHANGE_TORQUE_X = 0, 3
RECORD_TIME, RECORD_CENTRE_X, RECORD_VELOCITY_X, RECORD_FORCE_X, RECORD_TORQUE_X, RECORD_OMEGA = 0, 1, 4, 7, 10, 13


def _check() -> None:
    for prefix, fields in (("STEP", STEP_FIELDS), ("MATERIAL", MATERIAL_FIELDS), ("BODY", BODY_FIELDS),
                           ("EXCHANGE", EXCHANGE_FIELDS), ("RECORD", RECORD_FIELDS)):
        for name, value in globals().items():
            if name.startswith(prefix + "_") and isinstance(value, int) and not name.endswith("_COUNT"):
                assert fields[value] == name[len(prefix) + 1:].lower(), name


_check()
