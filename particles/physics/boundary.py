"""The grid's boundary rule: a node of soil against a rigid surface (a bin wall, a platen, the wheel's rim) keeps
its velocity where it moves away from the surface, and otherwise loses the part that would enter it, its tangential
part slowed by Coulomb friction (the impulse-based rule of Stomakhin et al. 2013, "A material point method for snow
simulation", section 8, written here in the body's frame):

    v_rel = v - v_body,  v_n = v_rel . n;   if v_n < 0:  v_rel <- max(|v_t| + mu v_n, 0) v_t / |v_t|         (eq. B1)

A mirror plane of normal n (the half of a bin that is symmetric about it) holds the normal part both ways, the
tangential part free:  v <- v - (v . n) n                                                                  (eq. B3)

The impulse the rule gives a node of mass m is m (v_after - v_before); the body feels its opposite. Surfaces are
signed distances with outward normals: a cylinder about y (the wheel) and an axis-aligned box (a platen).
"""


def make_boundary(ops):
    Vec3 = ops.vec3_type

    @ops.func
    def collide(v: Vec3, body_velocity: Vec3, normal: Vec3, friction: float) -> Vec3:
        """eq. B1."""
        relative = v - body_velocity
        approach = ops.dot(relative, normal)
        tangent = relative - approach * normal
        sliding = ops.length(tangent)
        kept = ops.max(sliding + friction * approach, 0.0) / ops.max(sliding, 1e-20)
        return ops.where(approach < 0.0, body_velocity + kept * tangent, v)

    @ops.func
    def rigid_velocity(r: Vec3, velocity: Vec3, omega: float) -> Vec3:
        """The velocity of the body's point at r from its centre: v + omega e_y x r."""
        return Vec3(velocity[0] + omega * r[2], velocity[1], velocity[2] - omega * r[0])

    @ops.func
    def cylinder_distance(r: Vec3, radius: float, half_width: float):
        """Signed distance of r (from the centre) to a cylinder of axis y, and the outward normal there."""
        radial = ops.sqrt(r[0] * r[0] + r[2] * r[2])
        radial_excess = radial - radius
        side_excess = ops.abs(r[1]) - half_width
        outward = ops.where(radial > 1e-12, Vec3(r[0] / ops.max(radial, 1e-12), 0.0, r[2] / ops.max(radial, 1e-12)),
                            Vec3(0.0, 0.0, -1.0))
        side = Vec3(0.0, ops.where(r[1] >= 0.0, 1.0, -1.0), 0.0)
        out_radial = ops.max(radial_excess, 0.0)
        out_side = ops.max(side_excess, 0.0)
        outside = ops.sqrt(out_radial * out_radial + out_side * out_side)
        corner = (out_radial * outward + out_side * side) * (1.0 / ops.max(outside, 1e-20))
        normal = ops.where(outside > 0.0, corner, ops.where(radial_excess > side_excess, outward, side))
        return outside + ops.min(ops.max(radial_excess, side_excess), 0.0), normal

    @ops.func
    def box_distance(r: Vec3, half: Vec3):
        """Signed distance of r (from the centre) to an axis-aligned box of half extents ``half``, and the outward
        normal there."""
        qx = ops.abs(r[0]) - half[0]
        qy = ops.abs(r[1]) - half[1]
        qz = ops.abs(r[2]) - half[2]
        sx = ops.where(r[0] >= 0.0, 1.0, -1.0)
        sy = ops.where(r[1] >= 0.0, 1.0, -1.0)
        sz = ops.where(r[2] >= 0.0, 1.0, -1.0)
        out = Vec3(ops.max(qx, 0.0) * sx, ops.max(qy, 0.0) * sy, ops.max(qz, 0.0) * sz)
        outside = ops.length(out)
        deepest = ops.max(qx, ops.max(qy, qz))
        inner = ops.where(qx >= deepest, Vec3(sx, 0.0, 0.0), ops.where(qy >= deepest, Vec3(0.0, sy, 0.0),
                                                                        Vec3(0.0, 0.0, sz)))
        normal = ops.where(outside > 0.0, out * (1.0 / ops.max(outside, 1e-20)), inner)
        return outside + ops.min(deepest, 0.0), normal

    @ops.func
    def wall(v: Vec3, normal: Vec3, friction: float) -> Vec3:
        """eq. B1 against a fixed bin wall."""
        return collide(v, Vec3(0.0, 0.0, 0.0), normal, friction)

    @ops.func
    def mirror(v: Vec3, normal: Vec3) -> Vec3:
        """eq. B3."""
        return v - ops.dot(v, normal) * normal

    return ops.namespace(collide=collide, rigid_velocity=rigid_velocity, cylinder_distance=cylinder_distance,
                         box_distance=box_distance, wall=wall, mirror=mirror)
