"""The particle soil's physics, written once against a backend's ``ops`` (see ``terrasim.particles.backends.base``)."""

from terrasim.particles import layout
from terrasim.particles.physics.boundary import make_boundary
from terrasim.particles.physics.constitutive import make_constitutive
from terrasim.particles.physics.decomposition import make_decomposition
from terrasim.particles.physics.transfer import make_transfer
from terrasim.particles.physics.weights import make_weights


def make_physics(ops):
    """Every body of the step compiled for ``ops``: ``weights``, ``decomposition``, ``constitutive``, ``boundary``,
    ``transfer``."""
    weights = make_weights(ops)
    decomposition = make_decomposition(ops)
    constitutive = make_constitutive(ops, layout, decomposition)
    boundary = make_boundary(ops)
    transfer = make_transfer(ops, layout, weights, constitutive, boundary)
    return ops.namespace(weights=weights, decomposition=decomposition, constitutive=constitutive, boundary=boundary,
                         transfer=transfer)
