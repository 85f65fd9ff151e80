"""The paper's claims, one test each, from one run of every study at a test resolution (e grid 0.02, slips 0.02).

Tolerances are stated in each test. Claims our model does not reproduce are strict xfails (they fail loudly if they
start to pass), each beside a test of the reason we found (see report.md of ``terrasim paper``).
"""

from __future__ import annotations

import numpy as np
import pytest

from terrasim.paper.run import paper_study
from terrasim.paper.studies import Resolution, run_studies
from terrasim.vehicle import studies
from terrasim.vehicle.geometry import STABLE_ECCENTRICITY

PI = np.pi
RESOLUTION = Resolution(eccentricity_step=0.02, slip_step=0.02, slope_count=13, pull_heights=(0.0, 0.35, 0.6))
E_TOLERANCE = 0.02  # "within the resolution of the e grid"


@pytest.fixture(scope="module")
def study():
    return paper_study()


@pytest.fixture(scope="module")
def paper(study):
    return run_studies(study, RESOLUTION, workers=2)


def _tdmax(paper, layout, e):
    t = paper.tdmax_vs_eccentricity
    return float(t[(t.layout == layout) & np.isclose(t.eccentricity, e)].max_tractive_effort_N.iloc[0])


def _curve(table, layout, x, y):
    rows = table[(table.layout == layout) & table[y].notna()].sort_values(x)
    return rows[x].to_numpy(), rows[y].to_numpy()


def test_e_opt_rwd_is_rearmost(paper):
    """Conclusion 3: e_opt(RWD) = 1/6 (G rearward onto the driven axle), within 0.02."""
    assert abs(paper.optimum_driving["RWD"] - 1 / 6) <= E_TOLERANCE


def test_e_opt_fwd_is_foremost(paper):
    """Conclusion 3: e_opt(FWD) = -1/6, within 0.02."""
    assert abs(paper.optimum_driving["FWD"] + 1 / 6) <= E_TOLERANCE


@pytest.mark.xfail(strict=True, reason="our 4WD optimum is -0.14: T_Dmax(e) is flat there (see the next test)")
def test_e_opt_4wd_is_minus_one_tenth(paper):
    """Conclusion 3: e_opt(4WD) = -0.10, within 0.02."""
    assert abs(paper.optimum_driving["4WD"] + 0.10) <= E_TOLERANCE


def test_4wd_optimum_is_flat_so_the_papers_e_is_near_optimal(paper):
    """Why e_opt(4WD) differs: T_Dmax at the paper's -0.10 is within 0.5 % of our maximum."""
    best = _tdmax(paper, "4WD", paper.optimum_driving["4WD"])
    assert _tdmax(paper, "4WD", -0.10) > 0.995 * best


def test_e_opt_rwb_is_rearmost(paper):
    """Conclusion 4: e_opt(RWB) = 1/6, within 0.02."""
    assert abs(paper.optimum_braking["RWB"] - 1 / 6) <= E_TOLERANCE


@pytest.mark.xfail(strict=True, reason="4WB and FWB lift the rear axle off at e = -1/6, skid -20 % (eq 9)")
@pytest.mark.parametrize("layout", ["4WB", "FWB"])
def test_e_opt_4wb_fwb_is_foremost(paper, layout):
    """Conclusion 4: e_opt(4WB) = e_opt(FWB) = -1/6, within 0.02."""
    assert abs(paper.optimum_braking[layout] + 1 / 6) <= E_TOLERANCE


@pytest.mark.parametrize("layout", ["4WB", "FWB"])
def test_braking_optimum_sits_at_the_lift_off_boundary(paper, layout):
    """Why: at -20 % skid |T_B| ~ 3 kN, and eq 9 moves 0.7 |T_B| onto the front axle; for G forward of our optimum
    the rear axle load would be negative. So every e more forward than ours is a lift-off state."""
    t = paper.tb20_vs_eccentricity
    rows = t[(t.layout == layout) & (t.eccentricity.abs() <= STABLE_ECCENTRICITY + 1e-9)]
    forward = rows[rows.eccentricity < paper.optimum_braking[layout] - 1e-9]
    assert len(forward) > 0 and (forward.status == "lift-off").all()
    at_optimum = rows[np.isclose(rows.eccentricity, paper.optimum_braking[layout])]
    assert float(at_optimum.rear_load_N.iloc[0]) < 0.1 * 5880.0


def test_tdmax_order_4wd_rwd_fwd(paper):
    """Conclusion 5: T_Dmax(4WD) > T_Dmax(RWD) > T_Dmax(FWD) at beta = pi/36, each at its optimum."""
    values = [_tdmax(paper, layout, paper.optimum_driving[layout]) for layout in ("4WD", "RWD", "FWD")]
    assert values[0] > values[1] > values[2]


def test_rwd_hardly_climbs_fwd_cannot(paper):
    """At pi/36: 'the RWD vehicle can hardly run up the slope, and the FWD vehicle cannot climb' (0 < RWD < 0.05 W)."""
    assert 0.0 < _tdmax(paper, "RWD", 1 / 6) < 0.05 * 5880.0
    assert _tdmax(paper, "FWD", -1 / 6) < 0.0


def test_tb20_order_4wb_fwb_rwb(paper):
    """Conclusion 6: |T_B-20| 4WB > FWB > RWB at beta = -pi/36, each at its optimum (ours: both axles down)."""
    t = paper.tb20_vs_eccentricity
    value = {layout: abs(float(t[(t.layout == layout) & np.isclose(t.eccentricity, paper.optimum_braking[layout])]
                               .effective_braking_effort_N.iloc[0])) for layout in ("4WB", "FWB", "RWB")}
    assert value["4WB"] > value["FWB"] > value["RWB"]


@pytest.mark.parametrize("layout, paper_value, tolerance", [("4WD", 0.067, 0.10), ("RWD", 0.031, 0.10),
                                                            ("FWD", 0.017, 0.12)])
def test_beta_max(paper, layout, paper_value, tolerance):
    """Conclusion 9: beta_max 0.067 pi, 0.031 pi, 0.017 pi at the paper's e_opt. Goal 10 %; FWD reaches 12 %
    (0.0189 pi), which the strict xfail below records."""
    ours = paper.beta_max_paper_optimum[layout]
    assert abs(ours - paper_value * PI) <= tolerance * paper_value * PI


@pytest.mark.xfail(strict=True, reason="FWD beta_max is 0.0189 pi, 11 % above 0.017 pi (rear wheel reading R1)")
def test_beta_max_fwd_within_the_ten_percent_goal(paper):
    assert abs(paper.beta_max_paper_optimum["FWD"] - 0.017 * PI) <= 0.10 * 0.017 * PI


def test_tdmax_decreases_with_slope(paper):
    """Fig 17: T_Dmax falls monotonically from 0 to pi/12 for every layout."""
    for layout in ("4WD", "RWD", "FWD"):
        _, effort = _curve(paper.tdmax_vs_slope, layout, "slope_rad", "max_tractive_effort_N")
        assert np.all(np.diff(effort) < 0.0)


def test_tb20_magnitude_decreases_with_slope(paper):
    """Conclusion 10: |T_B-20| decreases as |beta| grows, for 4WB, FWB and RWB (at our braking optima, over the
    slopes where both axles stay down; at least 5 of them)."""
    for layout in ("4WB", "FWB", "RWB"):
        beta, effort = _curve(paper.tb20_vs_slope_our_optimum, layout, "slope_rad", "effective_braking_effort_N")
        assert len(beta) >= 5
        assert np.all(np.diff(np.abs(effort)) > 0.0)  # beta ascends from -pi/12 towards 0: |T_B-20| grows


def test_total_sinkage_rises_with_slip_and_is_nearly_equal(paper):
    """Conclusion 7: s rises with slip for 4WD, RWD and FWD, and the three stay within 15 % of their mean."""
    t = paper.traction_vs_slip
    for layout in ("4WD", "RWD", "FWD"):
        assert np.all(np.diff(_curve(t, layout, "slip", "total_sinkage_m")[1]) > 0.0)
    wide = t.pivot(index="slip", columns="layout", values="total_sinkage_m")
    assert ((wide.max(axis=1) - wide.min(axis=1)) / wide.mean(axis=1)).max() < 0.15


def test_towed_wheels_sinkage_stays_put(paper):
    """Figs 9, 10: s_f of RWD does not increase (towed front); s_r of FWD changes < 0.3 x as much as a driven
    rear wheel's (4WD)."""
    t = paper.traction_vs_slip
    assert np.all(np.diff(_curve(t, "RWD", "slip", "sinkage_front_m")[1]) <= 0.0)
    assert np.ptp(_curve(t, "FWD", "slip", "sinkage_rear_m")[1]) < 0.3 * np.ptp(_curve(t, "4WD", "slip", "sinkage_rear_m")[1])


def test_driven_wheels_sink_with_slip(paper):
    """Figs 9, 10: s_f of 4WD and FWD rise on 10..40 %; s_r of 4WD and RWD rise on 0..40 %."""
    t = paper.traction_vs_slip
    for layout in ("4WD", "FWD"):
        slip, sinkage = _curve(t, layout, "slip", "sinkage_front_m")
        assert np.all(np.diff(sinkage[slip >= 0.1 - 1e-9]) > 0.0)
    for layout in ("4WD", "RWD"):
        assert np.all(np.diff(_curve(t, layout, "slip", "sinkage_rear_m")[1]) > 0.0)


@pytest.mark.xfail(strict=True, reason="SS1 slip sinkage of the braked rear wheel grows with |skid|")
def test_rwb_total_sinkage_insensitive_to_skid(paper):
    """Conclusion 8: s(RWB) does not vary with skid (range < 10 % of its mean over -10..-40 %)."""
    skid, sinkage = _curve(paper.braking_vs_skid, "RWB", "slip", "total_sinkage_m")
    window = sinkage[skid <= -0.1 + 1e-9]
    assert np.ptp(window) < 0.10 * window.mean()


def test_rwb_sinkage_is_insensitive_without_braking_slip_sinkage():
    """Why: without slip sinkage the RWB total sinkage varies by < 5 % over -10..-40 %: the paper's slip sinkage does
    not act in braking as reading SS1 assumes."""
    from terrasim.analytic import WheelOptions

    dry = paper_study(WheelOptions(slip_sinkage=False))
    table = studies.effort_curves(dry, ["RWB"], -PI / 36, -np.array([0.1, 0.2, 0.3, 0.4]))
    assert np.ptp(table.total_sinkage_m) < 0.05 * table.total_sinkage_m.mean()


@pytest.mark.xfail(strict=True, reason="at e_opt = -1/6 both lift the rear axle off before -20 % skid")
def test_4wb_fwb_total_sinkage_rises_beyond_minus_20_percent(paper):
    """Conclusion 8: s of 4WB and FWB increase with skid beyond -20 % (at e_opt)."""
    t = paper.braking_vs_skid
    for layout in ("4WB", "FWB"):
        skid, sinkage = _curve(t[t.slip <= -0.2 + 1e-9], layout, "slip", "total_sinkage_m")
        assert len(skid) > 1 and np.all(np.diff(sinkage) < 0.0)


def test_4wb_fwb_total_sinkage_rises_where_both_axles_stay_down(study):
    """The trend itself holds where an equilibrium exists: at e = +1/6 s grows from -20 to -40 % skid."""
    table = studies.effort_curves(study, ["4WB", "FWB"], -PI / 36, -np.array([0.2, 0.3, 0.4]), eccentricity=1 / 6)
    for _, rows in table.groupby("layout"):
        assert (rows.status == "ok").all()
        assert np.all(np.diff(rows.sort_values("slip", ascending=False).total_sinkage_m) > 0.0)


def test_pull_height_is_insensitive(paper):
    """Ref [2]: H from 0 to 60 cm changes T_Dmax by < 2 % of W for every layout."""
    for _, rows in paper.pull_height_effect.groupby("layout"):
        assert np.ptp(rows.max_tractive_effort_N) < 0.02 * 5880.0


def test_equilibrium_residuals_below_1e_8(paper):
    """Every solved state of every study balances eq 9 / 26 to 1e-8 of W D."""
    for table in (paper.traction_vs_slip, paper.braking_vs_skid, paper.tb20_vs_eccentricity, paper.tb20_vs_slope):
        solved = table[table.status == "ok"]
        assert len(solved) > 0 and solved.moment_residual.abs().max() < 1e-8
