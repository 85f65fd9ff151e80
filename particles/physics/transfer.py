"""One explicit MLS-MPM step (Hu et al. 2018, "A moving least squares material point method with displacement
discontinuity and two-way rigid body coupling", SIGGRAPH, section 4 and its 88-line reference), as four bodies a
shell runs over particles, nodes, particles and the bodies:

1. ``scatter`` (particle to grid): a particle of mass m, velocity v, affine velocity C and Kirchhoff stress tau adds
   to node i, at x_i - x_p = d, with weight w

       m_i += w m,    (m v)_i += w (m v + (m C - dt V0 (4 / h^2) tau) d)                                 (eq. M1)

   (the stress term is MLS-MPM's force -V0 tau grad w, exact for the quadratic B-spline's D = h^2 / 4 I).
2. ``node`` (grid update): v_i = (m v)_i / m_i + dt g, damped by 1 / (1 + dt zeta) where a virtual soil test asks
   for it, then each rigid body's boundary (``boundary.collide``, eq. B1) and the bin's walls. The impulse a body
   gives a node is added to the body's exchange: force -m_i (v_after - v_before) / dt and its moment about the
   body's centre; on a cylinder's rim face also, by the node's angle about the axle, its normal and shear parts
   (``layout.RIM_BINS``), which step 4 sums over the recorded steps: the stresses along the rim.
3. ``gather`` (grid to particle): v_p = sum w v_i, C = (4 / h^2) sum w v_i d^T, x += dt v_p,
   F <- (I + dt C) F, then the constitutive update (``constitutive.update``), which also gives the stress of the next
   scatter.                                                                                               (eq. M2)
   A body's ``clearance`` c guards its surface at the particles too: a new position closer than c (or inside) is
   moved out along the normal to distance c, its velocity and F left as M2 made them (mass and momentum unchanged);
   the nodes' boundary (B1) carries the body's force.                                                     (eq. B2)
4. ``advance_bodies`` (one thread): each body's free axes move under the exchanged force and its load, in float64
   (a wheel's centre moves by ~1e-8 m a step, below float32's resolution at 0.2 m), a free spin under the exchanged
   moment about y, I d(omega)/dt = T_y (explicit: the rim's nodes of mass m_band answer a change of omega with
   T_y's change m_band R^2 d(omega) / dt, stable while m_band R^2 < 2 I: ~0.005 against a wheel's 1 kg m^2);
   the step's record is written.

``inspect`` (between chunks of steps, not a part of the step) reduces the run's guards on the device: the
particles' largest speed squared (the time step's CFL bound) and, for each cylinder, how deep the deepest particle
centre lies inside it (its signed distance's negative, over the centres within the wheel's width), so that a chunk's
checks read back a few numbers, not every particle.
"""


PI = 3.141592653589793
BLOWN_UP = 1.0e30  # [m^2/s^2]: the guards' speed squared of a particle whose velocity is NaN or infinite


def make_transfer(ops, layout, weights, constitutive, boundary):
    L = layout
    Vec3, Mat3 = ops.vec3_type, ops.mat3_type
    Step = ops.vector_type(L.STEP_COUNT)
    Material = ops.vector_type(L.MATERIAL_COUNT)
    BINS_PER_RADIAN = L.RIM_BINS / (2.0 * PI)

    @ops.func
    def origin_of(step: Step) -> Vec3:
        return Vec3(step[L.STEP_ORIGIN_X], step[L.STEP_ORIGIN_X + 1], step[L.STEP_ORIGIN_X + 2])

    @ops.func
    def mirror_face(step: Step) -> int:
        """The y index of the y-low face's node: the mirror plane's, where the step makes it one (eq. B3)."""
        return int(step[L.STEP_WALL_NODES] + 0.5) - 1

    @ops.func
    def mirror_plane(step: Step) -> float:
        """The y of the y-low face, the mirror plane where the step makes it one (eq. B3)."""
        return step[L.STEP_ORIGIN_X + 1] + ops.real(mirror_face(step)) * step[L.STEP_CELL_SIZE]

    @ops.func
    def scatter_point(x: Vec3, momentum: Vec3, moment: Mat3, mass: float, lowest: int, step: Step,
                      grid_momentum: ops.grid_vec3, grid_mass: ops.grid_f):
        """eq. M1's sums for a point at x of ``momentum`` (m v) and ``moment`` (m C - dt V0 (4 / h^2) tau), to the
        nodes of y index ``lowest`` and up (a mirror image's stencil reaches past the lattice's first node)."""
        h = step[L.STEP_CELL_SIZE]
        i, j, k, f = weights.stencil(x, origin_of(step), 1.0 / h)
        wx = weights.axis_weights(f[0])
        wy = weights.axis_weights(f[1])
        wz = weights.axis_weights(f[2])
        for a in range(3):
            for b in range(3):
                if j + b >= lowest:
                    for c in range(3):
                        weight = weights.pick(wx, a) * weights.pick(wy, b) * weights.pick(wz, c)
                        ops.atomic_add_vec3(grid_momentum, i + a, j + b, k + c,
                                            weight * (momentum + moment @ weights.offset(a, b, c, f, h)))
                        ops.atomic_add_scalar(grid_mass, i + a, j + b, k + c, weight * mass)

    @ops.func
    def scatter(p: int, position: ops.particles_vec3, velocity: ops.particles_vec3, affine: ops.particles_mat3,
                stress: ops.particles_mat3, step: Step, grid_momentum: ops.grid_vec3, grid_mass: ops.grid_f):
        """eq. M1 for particle p; where the y-low face is a mirror plane (eq. B3) and p lies within 2.5 h of it, its
        mirror image too (y, v_y and the yx, yz terms of C and tau negated), to the nodes down to one beyond the
        plane: those this side's particles read (a particle within h / 2 of the plane reads that one) hold what the
        whole, symmetric bed would give them."""
        dt = step[L.STEP_DT]
        h = step[L.STEP_CELL_SIZE]
        mass = step[L.STEP_PARTICLE_MASS]
        moment = mass * affine[p] - (dt * step[L.STEP_PARTICLE_VOLUME] * 4.0 / (h * h)) * stress[p]
        momentum = mass * velocity[p]
        x = position[p]
        scatter_point(x, momentum, moment, mass, 0, step, grid_momentum, grid_mass)
        if step[L.STEP_MIRROR_Y_LOW] > 0.5:
            plane = mirror_plane(step)
            if x[1] - plane < 2.5 * h:
                m = moment
                scatter_point(Vec3(x[0], 2.0 * plane - x[1], x[2]), Vec3(momentum[0], -momentum[1], momentum[2]),
                              Mat3(m[0, 0], -m[0, 1], m[0, 2], -m[1, 0], m[1, 1], -m[1, 2], m[2, 0], -m[2, 1],
                                   m[2, 2]), mass, mirror_face(step) - 1, step, grid_momentum, grid_mass)

    @ops.func
    def body_distance(b: int, x: Vec3, bodies: ops.table_d):
        """x from body b's centre, its signed distance to the body's surface and the outward normal there."""
        centre = Vec3(ops.narrow(bodies[b, L.BODY_CENTRE_X]), ops.narrow(bodies[b, L.BODY_CENTRE_X + 1]),
                      ops.narrow(bodies[b, L.BODY_CENTRE_X + 2]))
        size = Vec3(ops.narrow(bodies[b, L.BODY_SIZE_X]), ops.narrow(bodies[b, L.BODY_SIZE_X + 1]),
                    ops.narrow(bodies[b, L.BODY_SIZE_X + 2]))
        r = x - centre
        distance = 0.0
        normal = Vec3(0.0, 0.0, 1.0)
        if bodies[b, L.BODY_SHAPE] < 0.5:
            distance, normal = boundary.cylinder_distance(r, size[0], size[1])
        else:
            distance, normal = boundary.box_distance(r, size)
        return r, distance, normal

    @ops.func
    def rim_part(b: int, r: Vec3, normal: Vec3, force: Vec3, rim: ops.table_f):
        """A node's force on cylinder b's rim face (not its sides) at r from the axle, added to its angle's bin of
        ``rim``: the normal part -F.n (a pressure) and the shear part -F.e_s, e_s the rim surface's direction of
        motion as it turns forward (e_y x r / |r|: a driving rim's thrust is positive; R times it is the torque)."""
        if ops.abs(normal[1]) < 0.5:
            radial = ops.max(ops.sqrt(r[0] * r[0] + r[2] * r[2]), 1e-12)
            angle = ops.atan2(r[0], -r[2])
            k = ops.min(ops.max(ops.floor_int((angle + PI) * BINS_PER_RADIAN), 0), L.RIM_BINS - 1)
            surface = Vec3(r[2] / radial, 0.0, -r[0] / radial)
            ops.atomic_add_table(rim, b, 2 * k + L.RIM_NORMAL, -ops.dot(force, normal))
            ops.atomic_add_table(rim, b, 2 * k + L.RIM_SHEAR, -ops.dot(force, surface))

    @ops.func
    def body_contact(b: int, x: Vec3, v: Vec3, mass: float, dt: float, own: float, bodies: ops.table_d,
                     exchange: ops.table_f, rim: ops.table_f) -> Vec3:
        """Body b's boundary at a node at x of velocity v and mass m: the velocity it leaves (eq. B1) and, added to
        the body's exchange, ``own`` of the force and moment the node puts on the body (and to ``rim``, a
        cylinder's): 1, or by a mirror plane 1/2 on it and 0 beyond it (the mirror image's side)."""
        r, distance, normal = body_distance(b, x, bodies)
        held = v
        if distance < ops.narrow(bodies[b, L.BODY_BAND]):
            body_velocity = boundary.rigid_velocity(
                r, Vec3(ops.narrow(bodies[b, L.BODY_VELOCITY_X]), ops.narrow(bodies[b, L.BODY_VELOCITY_X + 1]),
                        ops.narrow(bodies[b, L.BODY_VELOCITY_X + 2])), ops.narrow(bodies[b, L.BODY_OMEGA]))
            held = boundary.collide(v, body_velocity, normal, ops.narrow(bodies[b, L.BODY_FRICTION]))
            force = (own * mass / dt) * (v - held)
            moment = ops.cross(r, force)
            ops.atomic_add_table(exchange, b, L.EXCHANGE_FORCE_X, force[0])
            ops.atomic_add_table(exchange, b, L.EXCHANGE_FORCE_X + 1, force[1])
            ops.atomic_add_table(exchange, b, L.EXCHANGE_FORCE_X + 2, force[2])
            ops.atomic_add_table(exchange, b, L.EXCHANGE_TORQUE_X, moment[0])
            ops.atomic_add_table(exchange, b, L.EXCHANGE_TORQUE_X + 1, moment[1])
            ops.atomic_add_table(exchange, b, L.EXCHANGE_TORQUE_X + 2, moment[2])
            if bodies[b, L.BODY_SHAPE] < 0.5:
                rim_part(b, r, normal, force, rim)
        return held

    @ops.func
    def walls(v: Vec3, i: int, j: int, k: int, nx: int, ny: int, nz: int, step: Step) -> Vec3:
        """The bin's six walls, ``wall_nodes`` nodes thick, each with its friction (eq. B1); the y-low face a mirror
        plane where the step says so (eq. B3)."""
        n = int(step[L.STEP_WALL_NODES] + 0.5)
        mu = L.STEP_FRICTION_X_LOW
        held = v
        if i < n:
            held = boundary.wall(held, Vec3(1.0, 0.0, 0.0), step[mu])
        if i >= nx - n:
            held = boundary.wall(held, Vec3(-1.0, 0.0, 0.0), step[mu + 1])
        if step[L.STEP_MIRROR_Y_LOW] > 0.5:  # the nodes beyond the plane hold the mirror image's: left free
            if j == n - 1:
                held = boundary.mirror(held, Vec3(0.0, 1.0, 0.0))
        elif j < n:
            held = boundary.wall(held, Vec3(0.0, 1.0, 0.0), step[mu + 2])
        if j >= ny - n:
            held = boundary.wall(held, Vec3(0.0, -1.0, 0.0), step[mu + 3])
        if k < n:
            held = boundary.wall(held, Vec3(0.0, 0.0, 1.0), step[mu + 4])
        if k >= nz - n:
            held = boundary.wall(held, Vec3(0.0, 0.0, -1.0), step[mu + 5])
        return held

    @ops.func
    def node(i: int, j: int, k: int, grid_momentum: ops.grid_vec3, grid_mass: ops.grid_f, step: Step,
             bodies: ops.table_d, exchange: ops.table_f, rim: ops.table_f) -> Vec3:
        """The velocity node (i, j, k) gives back to the particles (step 2)."""
        mass = grid_mass[i, j, k]
        v = Vec3(0.0, 0.0, 0.0)
        if mass > 0.0:
            dt = step[L.STEP_DT]
            h = step[L.STEP_CELL_SIZE]
            gravity = Vec3(step[L.STEP_GRAVITY_X], step[L.STEP_GRAVITY_X + 1], step[L.STEP_GRAVITY_X + 2])
            v = (grid_momentum[i, j, k] * (1.0 / mass) + dt * gravity) * (1.0 / (1.0 + dt * step[L.STEP_DAMPING]))
            x = origin_of(step) + Vec3(ops.real(i) * h, ops.real(j) * h, ops.real(k) * h)
            own = 1.0
            if step[L.STEP_MIRROR_Y_LOW] > 0.5:
                face = mirror_face(step)
                own = ops.where(j > face, 1.0, ops.where(j == face, 0.5, 0.0))
            for b in range(bodies.shape[0]):
                if bodies[b, L.BODY_CONTACT] > 0.5:
                    v = body_contact(b, x, v, mass, dt, own, bodies, exchange, rim)
            v = walls(v, i, j, k, grid_mass.shape[0], grid_mass.shape[1], grid_mass.shape[2], step)
        return v

    @ops.func
    def cleared(x: Vec3, bodies: ops.table_d) -> Vec3:
        """x moved out along the surface's normal to each guarded body's clearance where it lies closer (eq. B2)."""
        kept = x
        for b in range(bodies.shape[0]):
            clearance = ops.narrow(bodies[b, L.BODY_CLEARANCE])
            if bodies[b, L.BODY_CONTACT] > 0.5 and clearance > 0.0:
                r, distance, normal = body_distance(b, kept, bodies)
                if distance < clearance:
                    kept = kept + (clearance - distance) * normal
        return kept

    @ops.func
    def gather(p: int, position: ops.particles_vec3, velocity: ops.particles_vec3, affine: ops.particles_mat3,
               deformation: ops.particles_mat3, stress: ops.particles_mat3, loose: ops.particles_f,
               dilation: ops.particles_f, step: Step, material: Material, grid_velocity: ops.grid_vec3,
               bodies: ops.table_d):
        """eq. M2 for particle p (its new position kept clear of the bodies, eq. B2), and its constitutive update."""
        dt = step[L.STEP_DT]
        h = step[L.STEP_CELL_SIZE]
        origin = origin_of(step)
        i, j, k, f = weights.stencil(position[p], origin, 1.0 / h)
        wx = weights.axis_weights(f[0])
        wy = weights.axis_weights(f[1])
        wz = weights.axis_weights(f[2])
        v = Vec3(0.0, 0.0, 0.0)
        spread = Mat3(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for a in range(3):
            for b in range(3):
                for c in range(3):
                    weight = weights.pick(wx, a) * weights.pick(wy, b) * weights.pick(wz, c)
                    node_velocity = grid_velocity[i + a, j + b, k + c]
                    v += weight * node_velocity
                    spread += weight * ops.outer(node_velocity, weights.offset(a, b, c, f, h))
        gradient = (4.0 / (h * h)) * spread
        moved = cleared(position[p] + dt * v, bodies)
        # a particle stays where its stencil lies on the lattice (the walls keep it there; this guards the memory)
        lo = 1.0 * h
        low_y = origin[1] + lo
        if step[L.STEP_MIRROR_Y_LOW] > 0.5:  # a mirror plane: this side's particles stay on it
            low_y = mirror_plane(step)
        position[p] = Vec3(
            ops.min(ops.max(moved[0], origin[0] + lo), origin[0] + ops.real(grid_velocity.shape[0] - 2) * h),
            ops.min(ops.max(moved[1], low_y), origin[1] + ops.real(grid_velocity.shape[1] - 2) * h),
            ops.min(ops.max(moved[2], origin[2] + lo), origin[2] + ops.real(grid_velocity.shape[2] - 2) * h))
        velocity[p] = v
        affine[p] = gradient
        identity = Mat3(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        elastic, loose_after, dilation_after, tau = constitutive.update(
            (identity + dt * gradient) @ deformation[p], loose[p], dilation[p], material)
        deformation[p] = elastic
        loose[p] = loose_after
        dilation[p] = dilation_after
        stress[p] = tau

    @ops.func
    def advance_bodies(record: int, time: ops.float64, step: Step, bodies: ops.table_d, exchange: ops.table_f,
                       records: ops.records_d, rim: ops.table_f, rim_sum: ops.table_d):
        """Step 4: the free axes of each body under the exchanged force and its load (semi-implicit Euler, float64),
        the prescribed ones at their velocity; the step's record and its rim forces added to ``rim_sum``; the
        exchange and the rim cleared for the next step."""
        dt = ops.wide(step[L.STEP_DT])
        for b in range(bodies.shape[0]):
            for a in range(3):
                if bodies[b, L.BODY_FREE_X + a] > 0.5:
                    bodies[b, L.BODY_VELOCITY_X + a] = bodies[b, L.BODY_VELOCITY_X + a] + dt * (
                        ops.wide(exchange[b, L.EXCHANGE_FORCE_X + a]) + bodies[b, L.BODY_LOAD_X + a]) \
                        / bodies[b, L.BODY_MASS]
                bodies[b, L.BODY_CENTRE_X + a] = bodies[b, L.BODY_CENTRE_X + a] + dt * bodies[b, L.BODY_VELOCITY_X + a]
            if bodies[b, L.BODY_FREE_SPIN] > 0.5:  # I d(omega)/dt = the soil's moment about y
                bodies[b, L.BODY_OMEGA] = bodies[b, L.BODY_OMEGA] + dt * ops.wide(
                    exchange[b, L.EXCHANGE_TORQUE_X + 1]) / bodies[b, L.BODY_SPIN_INERTIA]
            if record >= 0:
                records[record, b, L.RECORD_TIME] = time
                for a in range(3):
                    records[record, b, L.RECORD_CENTRE_X + a] = bodies[b, L.BODY_CENTRE_X + a]
                    records[record, b, L.RECORD_VELOCITY_X + a] = bodies[b, L.BODY_VELOCITY_X + a]
                    records[record, b, L.RECORD_FORCE_X + a] = ops.wide(exchange[b, L.EXCHANGE_FORCE_X + a])
                    records[record, b, L.RECORD_TORQUE_X + a] = ops.wide(exchange[b, L.EXCHANGE_TORQUE_X + a])
                records[record, b, L.RECORD_OMEGA] = bodies[b, L.BODY_OMEGA]
                for c in range(2 * L.RIM_BINS):
                    rim_sum[b, c] = rim_sum[b, c] + ops.wide(rim[b, c])
            for a in range(6):
                exchange[b, a] = 0.0
            for c in range(2 * L.RIM_BINS):
                rim[b, c] = 0.0

    @ops.func
    def inspect(p: int, position: ops.particles_vec3, velocity: ops.particles_vec3, bodies: ops.table_d,
                checks: ops.table_f):
        """Particle p's part of the guards: its speed squared into ``checks[0, 0]`` (``BLOWN_UP`` where it is NaN
        or infinite, which a max would pass over), and its centre's depth inside each cylinder b (where it lies
        within the cylinder's width) into ``checks[1 + b, 0]``, both by atomic max."""
        v = velocity[p]
        squared = ops.dot(v, v)
        ops.atomic_max_table(checks, 0, 0, ops.where(squared < BLOWN_UP, squared, BLOWN_UP))  # NaN, inf: the flag
        for b in range(bodies.shape[0]):
            if bodies[b, L.BODY_SHAPE] < 0.5:
                r, distance, normal = body_distance(b, position[p], bodies)
                if ops.abs(r[1]) < ops.narrow(bodies[b, L.BODY_SIZE_X + 1]):
                    ops.atomic_max_table(checks, 1 + b, 0, -distance)

    return ops.namespace(scatter=scatter, node=node, gather=gather, advance_bodies=advance_bodies,
                         body_contact=body_contact, body_distance=body_distance, rim_part=rim_part, cleared=cleared,
                         walls=walls,
                         inspect=inspect)
