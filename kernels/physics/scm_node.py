"""Chrono SCM's force model, per terrain node, as ``SCMTerrain`` applies it (docs/model.md §8.4), written once against
``ops``: the node's elastic trial, its Bekker yield, damping, Janosi shear along the sliding, and the force and
moment it puts on a rigid wheel. A node is a grid vertex (x_i, y_j) holding its undeformed level, its current
level and three remembered values (plastic sinkage, yield pressure, shear displacement), the terrain state.

Per node and time step dt, for a cylinder (axis along y) with centre (x_c, y_c, z_c), radius R, width B, centre
velocity (v_x, v_z) and angular speed omega about +y (forward rolling: omega > 0):

- S0 ray: the vertical through the node meets the rim's lower surface at z_w = z_c - sqrt(R^2 - (x_i - x_c)^2)
  where |x_i - x_c| < R and |y_j - y_c| <= B / 2; a hit where z_w lies within [level + up - down, level + up]
  (Chrono's test heights, 0.1 m and 0.5 m by default: a hit need not touch);
- S1 elastic trial: sinkage s = level0 - z_w, sigma = K (s - s_p); sigma < 0: no force, the node not in contact;
- S2 yield: where sigma > sigma_y, sigma = (Kc / b + Kphi) s^n, sigma_y = sigma, s_p = s - sigma / K;
- S3 damping: sigma += -R v_n, v_n the rim point's velocity along the terrain normal (here vertical, +z);
- S4 shear: k += |v_t| dt, v_t the rim point's velocity in the terrain's tangent plane (the soil at rest),
  tau = (c + sigma tan phi)(1 - exp(-k / J)), the force A tau opposing v_t; k = 0 out of contact;
- S5 force on the wheel A (tau t + sigma n) at the node's point (x_i, level), A = cell^2; moment about the centre;
  Bekker's b of the patch, 2 A / P of the hull of the nodes hit (``patch_one_over_b``);
- the node's level becomes level0 - s where in contact (it keeps the rim's imprint; no elastic rebound is drawn).

The terrain normal is the vertical here: a flat grid. A sloped grid's cell normal is left to do (docs/model.md §8.4).
"""

import types

# the force and moment one node puts on the wheel, and its new state (``node_contact``'s vector)
NODE_FIELDS = ("force_x", "force_z", "moment_y", "sinkage_plastic", "sigma_yield", "shear_displacement", "level",
               "in_contact")
NODE_FORCE_X, NODE_FORCE_Z, NODE_MOMENT_Y, NODE_SINKAGE_PLASTIC, NODE_SIGMA_YIELD, NODE_SHEAR, NODE_LEVEL, \
    NODE_IN_CONTACT = range(len(NODE_FIELDS))
TEST_HEIGHT_UP = 0.1  # [m] Chrono's default ray test heights above and below a node's level
TEST_HEIGHT_DOWN = 0.5


def make_scm_nodes(ops) -> types.SimpleNamespace:
    """The node law compiled for ``ops``."""
    Node = ops.vector_type(len(NODE_FIELDS))

    @ops.func
    def rim_bottom(dx: float, radius: float) -> float:
        """How far below the centre the rim's lower surface is at dx ahead of it (S0) [m]; 0 outside |dx| < R."""
        return ops.sqrt(ops.max(radius * radius - dx * dx, 0.0))

    @ops.func
    def ray_hit(x: float, y: float, level: float, centre_x: float, centre_y: float, centre_z: float, radius: float,
                width: float, test_up: float, test_down: float):
        """S0: whether the node's vertical test ray meets the rim (1 or 0), and the rim's lower surface there [m]."""
        dx = x - centre_x
        inside = ops.where(ops.abs(dx) < radius, 1.0, 0.0) * ops.where(ops.abs(y - centre_y) <= 0.5 * width, 1.0,
                                                                         0.0)
        bottom = centre_z - rim_bottom(dx, radius)
        hit = inside * ops.where(bottom <= level + test_up, 1.0, 0.0) * ops.where(
            bottom >= level + test_up - test_down, 1.0, 0.0)
        return hit, bottom

    @ops.func
    def patch_one_over_b(x_low: float, x_high: float, y_low: float, y_high: float) -> float:
        """S5's 1/b = P / (2 A) of a wheel's patch: the nodes its rays hit, spanning [x_low, x_high] x [y_low, y_high]
        (their convex hull, as Chrono takes it, is that box for a cylinder on a level grid: its hits fill whole node
        columns across its width); 0 where the patch has no area (below 1e-6 m^2, Chrono's rule)."""
        length = ops.max(x_high - x_low, 0.0)
        width = ops.max(y_high - y_low, 0.0)
        area = length * width
        return ops.where(area >= 1e-6, (length + width) / ops.max(area, 1e-30), 0.0)

    @ops.func
    def node_contact(
        # Model (the node's initial level and the initial terrain's normal there, in the x-z plane):
        x: float, cell_size: float, level_initial: float, normal_x: float, normal_z: float,
        # Soil (SCM's names):
        Kphi: float, Kc: float, n: float, cohesion: float, mu: float, janosi: float, elastic_K: float, damping_R: float,
        # Wheel (control) and its ray hit (``ray_hit``):
        centre_x: float, centre_z: float, velocity_x: float, velocity_z: float, omega: float, one_over_b: float,
        dt: float, hit: float, bottom: float,
        # State in:
        level: float, sinkage_plastic: float, sigma_yield: float, shear_displacement: float,
    ):
        """One node's S1-S5 for one time step: its force and moment on the wheel and its new state
        (``NODE_FIELDS``). As Chrono's nodes: the sinkage along the initial terrain's normal n (the vertical depth
        times n_z), the normal force along n, the shear against the rim's sliding in the plane normal to n; on level
        ground n = (0, 1), vertical."""
        dx = x - centre_x
        sinkage = normal_z * (level_initial - bottom)
        trial = elastic_K * (sinkage - sinkage_plastic)  # S1
        touch = hit * ops.where(trial >= 0.0, 1.0, 0.0)
        # S2: Bekker's pressure caps the trial; the plastic sinkage and the yield pressure move with it
        yields = touch * ops.where(trial > sigma_yield, 1.0, 0.0)
        bekker = (one_over_b * Kc + Kphi) * ops.pow(ops.max(sinkage, 0.0), n)
        sigma = ops.where(yields > 0.5, bekker, trial)
        new_yield = ops.where(yields > 0.5, bekker, sigma_yield)
        new_plastic = ops.where(yields > 0.5, sinkage - bekker / elastic_K, sinkage_plastic)
        # the rim point's velocity at the node (x, level): centre velocity + omega x r, r = (dx, level - centre_z)
        rz = level - centre_z
        point_vx = velocity_x + omega * rz
        point_vz = velocity_z - omega * dx
        normal_speed = point_vx * normal_x + point_vz * normal_z
        sigma = sigma - damping_R * normal_speed  # S3 (a rim moving into the soil presses harder)
        slide_x = point_vx - normal_speed * normal_x  # the sliding, in the plane normal to n
        slide_z = point_vz - normal_speed * normal_z
        slide = ops.sqrt(slide_x * slide_x + slide_z * slide_z)
        shear = ops.where(touch > 0.5, shear_displacement + slide * dt, 0.0)  # S4
        tau = (cohesion + sigma * mu) * (1.0 - ops.exp(-shear / janosi))
        area = cell_size * cell_size
        against = ops.where(slide > 0.0, -1.0 / ops.max(slide, 1e-30), 0.0)  # opposing the sliding
        force_x = touch * area * (sigma * normal_x + tau * slide_x * against)
        force_z = touch * area * (sigma * normal_z + tau * slide_z * against)
        moment_y = rz * force_x - dx * force_z  # S5: (r x F)_y
        new_level = ops.where(touch > 0.5, level_initial - sinkage / normal_z, level)
        return Node(force_x, force_z, moment_y, new_plastic, new_yield, shear, new_level, touch)

    return types.SimpleNamespace(ray_hit=ray_hit, patch_one_over_b=patch_one_over_b, node_contact=node_contact,
                                 rim_bottom=rim_bottom, Node=Node)


__all__ = ["make_scm_nodes", "NODE_FIELDS", "TEST_HEIGHT_UP", "TEST_HEIGHT_DOWN"]
