"""The sand's stress update: Hencky elasticity and the Drucker-Prager return mapping in principal log strains (Klar
et al. 2016, "Drucker-Prager elastoplasticity for sand animation", SIGGRAPH, section 5), with cohesion, dilatancy
and the volume a particle gains when it loses contact (their "volume correction").

A particle carries its elastic deformation gradient F (plastic flow is what the projection removes from it). The
trial F = U diag(sigma) V^T gives the principal Hencky strains eps = log(sigma) (U and sigma from the eigen-
decomposition of F F^T, ``decomposition``; the new F is U diag(sigma' / sigma) U^T F, written F + U diag(sigma' /
sigma - 1) U^T F so that an elastic step leaves F's bits alone; V never needed) and

    tau_i = 2 mu eps_i + lambda tr(eps)                            (Kirchhoff stress, principal; eq. H1)
    f = 2 mu |dev eps| + alpha (3 lambda + 2 mu) tr(eps) - k       (= |dev tau| + alpha tr(tau) - k; eq. P1)

f <= 0 is elastic. Otherwise the flow d eps_p = dgamma (dev eps / |dev eps| + alpha_psi I) brings f to 0:

    dgamma = f / (2 mu + 3 (3 lambda + 2 mu) alpha alpha_psi)                                           (eq. P2)

unless the deviatoric part would reverse (|dev eps| < dgamma): then the particle is at the apex, in tension or out of
contact, and its strain becomes the apex's, isotropic with tr(tau) = k / alpha (zero stress for a cohesionless
sand). The trace it had beyond the apex is volume the sand gained by separating; kept as ``loose``, it is given back
before the next compression stresses the particle (eq. V1), so that sand thrown up and landing again packs as dense
as it was, not looser. alpha_psi is the dilatancy's while the plastic log-volume ``dilation`` is below its limit,
then 0 (isochoric flow: critical state).
"""

# Singular values of a trial F are floored here before the logarithm: an elastic compression beyond 95 % never comes
# from sand (its elastic strains are below 1 %), only from a particle that a broken step inverted.
SINGULAR_FLOOR = 0.05


def make_constitutive(ops, layout, decomposition):
    L = layout
    Vec3, Mat3 = ops.vec3_type, ops.mat3_type
    Material = ops.vector_type(L.MATERIAL_COUNT)

    @ops.func
    def diagonal(d: Vec3) -> Mat3:
        return Mat3(d[0], 0.0, 0.0, 0.0, d[1], 0.0, 0.0, 0.0, d[2])

    @ops.func
    def principal_stress(strain: Vec3, shear: float, lame: float) -> Vec3:
        """eq. H1."""
        trace = strain[0] + strain[1] + strain[2]
        return Vec3(2.0 * shear * strain[0] + lame * trace, 2.0 * shear * strain[1] + lame * trace,
                    2.0 * shear * strain[2] + lame * trace)

    @ops.func
    def return_mapping(strain: Vec3, dilation: float, material: Material):
        """The principal elastic strains after the projection (eqs P1, P2 or the apex), the volume released at the
        apex (the trial's trace beyond it), and the plastic log-volume after the step."""
        shear = material[L.MATERIAL_SHEAR_MODULUS]
        bulk3 = 3.0 * material[L.MATERIAL_LAME] + 2.0 * shear  # 3 K: tr(tau) = 3 K tr(eps)
        alpha = material[L.MATERIAL_FRICTION_SLOPE]
        apex = material[L.MATERIAL_APEX]
        flow = ops.where(dilation < material[L.MATERIAL_DILATION_LIMIT], material[L.MATERIAL_DILATANCY_SLOPE], 0.0)
        trace = strain[0] + strain[1] + strain[2]
        mean = trace / 3.0
        deviator = Vec3(strain[0] - mean, strain[1] - mean, strain[2] - mean)
        deviator_norm = ops.sqrt(ops.dot(deviator, deviator))
        excess = 2.0 * shear * deviator_norm + alpha * bulk3 * trace - apex  # eq. P1
        dgamma = excess / (2.0 * shear + 3.0 * bulk3 * alpha * flow)  # eq. P2
        apex_trace = apex / (alpha * bulk3)
        unit = deviator * (1.0 / ops.max(deviator_norm, 1e-20))
        on_cone = strain - dgamma * unit - (dgamma * flow) * Vec3(1.0, 1.0, 1.0)
        at_apex = Vec3(apex_trace / 3.0, apex_trace / 3.0, apex_trace / 3.0)
        yielding = ops.where(excess > 0.0, 1.0, 0.0)
        apex_flag = yielding * ops.where(deviator_norm - dgamma <= 0.0, 1.0, 0.0)
        cone_flag = yielding - apex_flag
        projected = ops.where(apex_flag > 0.5, at_apex, ops.where(cone_flag > 0.5, on_cone, strain))
        released = apex_flag * ops.max(trace - apex_trace, 0.0)
        return projected, released, dilation + cone_flag * 3.0 * dgamma * flow

    @ops.func
    def update(trial: Mat3, loose: float, dilation: float, material: Material):
        """The elastic F after plasticity, ``loose`` and ``dilation`` after the step, and the Kirchhoff stress."""
        squares, u = decomposition.eigen_symmetric(trial @ ops.transpose(trial))
        floor = SINGULAR_FLOOR * SINGULAR_FLOOR
        strain = Vec3(0.5 * ops.log(ops.max(squares[0], floor)), 0.5 * ops.log(ops.max(squares[1], floor)),
                      0.5 * ops.log(ops.max(squares[2], floor)))
        # eq. V1: a compression first takes back the volume the particle gained out of contact
        taken = ops.min(loose, ops.max(-(strain[0] + strain[1] + strain[2]), 0.0))
        corrected = strain + (taken / 3.0) * Vec3(1.0, 1.0, 1.0)
        projected, released, dilation_after = return_mapping(corrected, dilation, material)
        change = Vec3(ops.exp(projected[0] - strain[0]) - 1.0, ops.exp(projected[1] - strain[1]) - 1.0,
                      ops.exp(projected[2] - strain[2]) - 1.0)  # sigma' / sigma - 1: 0 where the step is elastic
        # F moves by the projection only: u u^T is I to rounding alone, and F <- u u^T F each step drifts its volume
        elastic = trial + u @ diagonal(change) @ ops.transpose(u) @ trial
        stress = u @ diagonal(principal_stress(projected, material[L.MATERIAL_SHEAR_MODULUS],
                                               material[L.MATERIAL_LAME])) @ ops.transpose(u)
        return elastic, loose - taken + released, dilation_after, stress

    return ops.namespace(diagonal=diagonal, principal_stress=principal_stress, return_mapping=return_mapping,
                         update=update)
