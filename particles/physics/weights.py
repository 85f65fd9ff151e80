"""Quadratic B-spline weights of a particle's 3 x 3 x 3 stencil of lattice nodes.

A particle at lattice coordinate g = (x - origin) / h (per axis) takes the nodes base, base + 1, base + 2 with
base = floor(g - 1/2); its distance from node base + o, in cells, is f - o with f = g - base in [1/2, 3/2). The
quadratic B-spline N(d) (Steffen et al. 2008; the kernel of Hu et al. 2018's MLS-MPM) gives

    N(f) = (3/2 - f)^2 / 2,   N(f - 1) = 3/4 - (f - 1)^2,   N(f - 2) = (f - 1/2)^2 / 2            (eq. W1)

which sum to 1 for any f (partition of unity: the grid's mass is the particles'), and its inertia-like tensor is
D = h^2 / 4 I, so MLS-MPM's affine transfer scales by D^-1 = 4 / h^2.
"""


def make_weights(ops):
    Vec3 = ops.vec3_type

    @ops.func
    def stencil(x: Vec3, origin: Vec3, inverse_cell: float):
        """The stencil's lowest node (i, j, k) and the particle's distance from it in cells, f (eq. W1)."""
        gx = (x[0] - origin[0]) * inverse_cell
        gy = (x[1] - origin[1]) * inverse_cell
        gz = (x[2] - origin[2]) * inverse_cell
        i = ops.floor_int(gx - 0.5)
        j = ops.floor_int(gy - 0.5)
        k = ops.floor_int(gz - 0.5)
        return i, j, k, Vec3(gx - ops.real(i), gy - ops.real(j), gz - ops.real(k))

    @ops.func
    def axis_weights(f: float) -> Vec3:
        """The weights of stencil nodes base, base + 1, base + 2 along one axis (eq. W1)."""
        return Vec3(0.5 * (1.5 - f) * (1.5 - f), 0.75 - (f - 1.0) * (f - 1.0), 0.5 * (f - 0.5) * (f - 0.5))

    @ops.func
    def pick(w: Vec3, o: int) -> float:
        """w[o], without indexing a local vector by a loop's variable (Taichi runs ``range`` loops as loops, and
        such an index moves the vector to memory)."""
        return ops.where(o == 0, w[0], ops.where(o == 1, w[1], w[2]))

    @ops.func
    def offset(a: int, b: int, c: int, f: Vec3, cell_size: float) -> Vec3:
        """Node base + (a, b, c) less the particle's position [m]."""
        return Vec3((ops.real(a) - f[0]) * cell_size, (ops.real(b) - f[1]) * cell_size,
                    (ops.real(c) - f[2]) * cell_size)

    return ops.namespace(stencil=stencil, axis_weights=axis_weights, pick=pick, offset=offset)
