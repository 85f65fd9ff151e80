"""The one place where the paper's units meet SI.

Muro (1997) prints lengths in cm, forces in kN (or N), torques in kN cm, stresses in kPa or N cm^-2, speeds in cm/s,
and Bekker moduli in N cm^-(n+1) and N cm^-(n+2). Everything inside terrasim is SI (m, N, Pa, N m, m/s, rad);
scene files written in the paper's units declare ``units = "paper"`` and are converted here, once, when loaded.
Each conversion has its inverse so a test can round-trip a Table 1 constant.
"""

from __future__ import annotations

METRE_PER_CM = 1.0e-2
NEWTON_PER_KN = 1.0e3
PASCAL_PER_KPA = 1.0e3
PASCAL_PER_N_PER_CM2 = 1.0e4
CM_PER_METRE = 1.0 / METRE_PER_CM


def cm_to_m(value: float) -> float:
    """Length: cm -> m."""
    return value * METRE_PER_CM


def m_to_cm(value: float) -> float:
    """Length: m -> cm."""
    return value / METRE_PER_CM


def kn_to_n(value: float) -> float:
    """Force: kN -> N."""
    return value * NEWTON_PER_KN


def n_to_kn(value: float) -> float:
    """Force: N -> kN."""
    return value / NEWTON_PER_KN


def kpa_to_pa(value: float) -> float:
    """Stress: kPa -> Pa."""
    return value * PASCAL_PER_KPA


def pa_to_kpa(value: float) -> float:
    """Stress: Pa -> kPa."""
    return value / PASCAL_PER_KPA


def per_cm_to_per_m(value: float) -> float:
    """Inverse length (the Janosi-Hanamoto rate ``a``): cm^-1 -> m^-1."""
    return value * CM_PER_METRE


def per_m_to_per_cm(value: float) -> float:
    """Inverse length: m^-1 -> cm^-1."""
    return value / CM_PER_METRE


def modulus_to_si(value: float, length_power: float) -> float:
    """Bekker-type modulus: N cm^-(p) -> N m^-(p), with p = n+1 (k_c) or n+2 (k_phi).

    A pressure-sinkage law p = k z^n with z in cm and k in N cm^-(n+2) gives N cm^-2; the same law in SI needs
    k * 100^(n+2), since 1 N cm^-p = 100^p N m^-p.
    """
    return value * CM_PER_METRE**length_power


def modulus_to_paper(value: float, length_power: float) -> float:
    """Bekker-type modulus: N m^-(p) -> N cm^-(p)."""
    return value / CM_PER_METRE**length_power


def slip_sinkage_coefficient_to_si(c0_paper: float, c1: float, c2: float) -> float:
    """Slip-sinkage coefficient of s_s = c0 p^c1 j^c2: from (s cm, p kPa, j cm) to (s m, p Pa, j m).

    s_m = 0.01 c0 (p_Pa / 1000)^c1 (100 j_m)^c2, so c0_SI = c0 * 0.01 * 1000^-c1 * 100^c2
    (unit m^(1-c2) Pa^-c1). The stress unit (kPa) is the reading of docs/model.md §3.5.
    """
    return c0_paper * METRE_PER_CM * PASCAL_PER_KPA ** (-c1) * CM_PER_METRE**c2


def slip_sinkage_coefficient_to_paper(c0_si: float, c1: float, c2: float) -> float:
    """Inverse of :func:`slip_sinkage_coefficient_to_si`."""
    return c0_si / (METRE_PER_CM * PASCAL_PER_KPA ** (-c1) * CM_PER_METRE**c2)
