"""The eigen-decomposition of a symmetric 3 x 3 matrix by cyclic Jacobi rotations (Golub and Van Loan, "Matrix
Computations", section 8.5.2), written once for every backend.

The stress update needs F's left singular vectors and values only: with B = F F^T = U diag(sigma^2) U^T, a change
of F's singular values sigma -> sigma' is F' = U diag(sigma' / sigma) U^T F and the Kirchhoff stress is
U diag(tau) U^T. The libraries' 3 x 3 SVDs differ: Warp's ``svd3`` rebuilt F to 1e-5 near the identity and 1e-2 on
random matrices, Taichi's ``ti.svd`` to 1.3e-6 and 1e-5 (2000 matrices each, float32): Warp's error showed as
stress noise of 1e-3 of the confinement in a triaxial path. One decomposition here gives both backends the same
arithmetic, to float32.

Each rotation zeroes one off-diagonal entry: with d = (a_qq - a_pp) / 2, t = a_pq / (d + sgn(d) sqrt(d^2 + a_pq^2))
(the smaller root: |angle| <= pi / 4), c = 1 / sqrt(1 + t^2), s = t c, J = I except J_pp = J_qq = c, J_pq = s,
J_qp = -s, and a <- J^T a J (only rows and columns p, q change), U <- U J. Convergence is quadratic; SWEEPS sweeps
of the three pairs take any symmetric 3 x 3 matrix to float32's resolution.
"""

SWEEPS = 4
# An entry below this fraction of its diagonal is left: a rotation by it changes the stress by ~2 mu 1e-8, under
# float32's rounding, and skipping it spares the converged sweeps' square roots and divisions.
RESOLUTION = 1e-8


def make_decomposition(ops):
    Vec3, Mat3 = ops.vec3_type, ops.mat3_type

    @ops.func
    def angle(app: float, aqq: float, apq: float):
        """(c, s) of the rotation that zeroes a_pq."""
        d = 0.5 * (aqq - app)
        root = ops.sqrt(d * d + apq * apq)
        denominator = d + ops.where(d >= 0.0, root, -root)
        usable = ops.abs(denominator) > 1e-30
        t = ops.where(usable, apq / ops.where(usable, denominator, 1.0), 0.0)
        c = 1.0 / ops.sqrt(1.0 + t * t)
        return c, t * c

    @ops.func
    def rotated(app: float, aqq: float, apq: float, arp: float, arq: float, c: float, s: float):
        """The entries J^T a J changes: (pp, qq, rp, rq); pq becomes 0, rr stays."""
        return (c * c * app - 2.0 * c * s * apq + s * s * aqq, s * s * app + 2.0 * c * s * apq + c * c * aqq,
                c * arp - s * arq, s * arp + c * arq)

    @ops.func
    def rotate01(a: Mat3, u: Mat3):
        """J^T a J and u J for J(0, 1) (r = 2): only rows and columns 0 and 1 change."""
        rotated_a = a
        rotated_u = u
        if ops.abs(a[0, 1]) > RESOLUTION * (ops.abs(a[0, 0]) + ops.abs(a[1, 1])):
            c, s = angle(a[0, 0], a[1, 1], a[0, 1])
            pp, qq, rp, rq = rotated(a[0, 0], a[1, 1], a[0, 1], a[2, 0], a[2, 1], c, s)
            rotated_a = Mat3(pp, 0.0, rp, 0.0, qq, rq, rp, rq, a[2, 2])
            rotated_u = Mat3(c * u[0, 0] - s * u[0, 1], s * u[0, 0] + c * u[0, 1], u[0, 2],
                             c * u[1, 0] - s * u[1, 1], s * u[1, 0] + c * u[1, 1], u[1, 2],
                             c * u[2, 0] - s * u[2, 1], s * u[2, 0] + c * u[2, 1], u[2, 2])
        return rotated_a, rotated_u

    @ops.func
    def rotate02(a: Mat3, u: Mat3):
        """J(0, 2) (r = 1)."""
        rotated_a = a
        rotated_u = u
        if ops.abs(a[0, 2]) > RESOLUTION * (ops.abs(a[0, 0]) + ops.abs(a[2, 2])):
            c, s = angle(a[0, 0], a[2, 2], a[0, 2])
            pp, qq, rp, rq = rotated(a[0, 0], a[2, 2], a[0, 2], a[1, 0], a[1, 2], c, s)
            rotated_a = Mat3(pp, rp, 0.0, rp, a[1, 1], rq, 0.0, rq, qq)
            rotated_u = Mat3(c * u[0, 0] - s * u[0, 2], u[0, 1], s * u[0, 0] + c * u[0, 2],
                             c * u[1, 0] - s * u[1, 2], u[1, 1], s * u[1, 0] + c * u[1, 2],
                             c * u[2, 0] - s * u[2, 2], u[2, 1], s * u[2, 0] + c * u[2, 2])
        return rotated_a, rotated_u

    @ops.func
    def rotate12(a: Mat3, u: Mat3):
        """J(1, 2) (r = 0)."""
        rotated_a = a
        rotated_u = u
        if ops.abs(a[1, 2]) > RESOLUTION * (ops.abs(a[1, 1]) + ops.abs(a[2, 2])):
            c, s = angle(a[1, 1], a[2, 2], a[1, 2])
            pp, qq, rp, rq = rotated(a[1, 1], a[2, 2], a[1, 2], a[0, 1], a[0, 2], c, s)
            rotated_a = Mat3(a[0, 0], rp, rq, rp, pp, 0.0, rq, 0.0, qq)
            rotated_u = Mat3(u[0, 0], c * u[0, 1] - s * u[0, 2], s * u[0, 1] + c * u[0, 2],
                             u[1, 0], c * u[1, 1] - s * u[1, 2], s * u[1, 1] + c * u[1, 2],
                             u[2, 0], c * u[2, 1] - s * u[2, 2], s * u[2, 1] + c * u[2, 2])
        return rotated_a, rotated_u

    @ops.func
    def eigen_symmetric(m: Mat3):
        """(eigenvalues, eigenvectors as U's columns) of the symmetric m = U diag(values) U^T."""
        a = m
        u = Mat3(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        for sweep in range(SWEEPS):
            a, u = rotate01(a, u)
            a, u = rotate02(a, u)
            a, u = rotate12(a, u)
        return Vec3(a[0, 0], a[1, 1], a[2, 2]), u

    return ops.namespace(eigen_symmetric=eigen_symmetric)
