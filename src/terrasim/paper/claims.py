"""The paper's claims (its 10 conclusions, the numbers of its abstract, the trends its figures describe), each
checked against our run with a stated tolerance.

A claim that does not reproduce carries a ``note`` with the evidence: what our model gives instead and why, with
the diagnostic numbers computed here (never by changing the model to fit).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from terrasim.analytic import WheelOptions
from terrasim.paper.studies import PaperResults
from terrasim.vehicle import studies
from terrasim.vehicle.equilibrium import STATUS_OK
from terrasim.vehicle.geometry import STABLE_ECCENTRICITY
from terrasim.vehicle.studies import PAPER_OPTIMUM, PAPER_SLOPE, Study
from terrasim.vehicle.wheel_model import AnalyticWheelModel

PI = np.pi
PAPER_BETA_MAX = {"4WD": 0.067 * PI, "RWD": 0.031 * PI, "FWD": 0.017 * PI}
ECCENTRICITY_TOLERANCE = 0.02  # the resolution of the e grid the issue allows
BETA_MAX_TOLERANCE = 0.10  # relative; the goal set for this reproduction
NEARLY_EQUAL = 0.15  # "almost the same value": spread over the mean at each slip
INSENSITIVE = 0.10  # "does not vary": range over the mean
H_INSENSITIVE = 0.02  # "insensitive" effect of H: range of T_Dmax over H = 0..60 cm, as a fraction of W


@dataclasses.dataclass
class Claim:
    claim: str
    description: str
    paper_value: str
    our_value: str
    tolerance: str
    passed: bool
    note: str = ""


def _fmt_e(value: float) -> str:
    for fraction, text in ((1 / 6, "1/6"), (-1 / 6, "-1/6")):
        if abs(value - fraction) < 1e-9:
            return text
    return f"{value:+.3f}"


def _curve(table: pd.DataFrame, layout: str, x: str, y: str) -> tuple[np.ndarray, np.ndarray]:
    rows = table[(table["layout"] == layout) & table[y].notna()].sort_values(x)
    return rows[x].to_numpy(), rows[y].to_numpy()


def _at(table: pd.DataFrame, layout: str, x: str, value: float, y: str) -> float:
    rows = table[(table["layout"] == layout) & np.isclose(table[x], value)]
    return float(rows[y].iloc[0]) if len(rows) and pd.notna(rows[y].iloc[0]) else float("nan")


def evaluate(results: PaperResults, study: Study) -> list[Claim]:
    """Every claim, in the order of the paper."""
    claims: list[Claim] = []
    weight = study.vehicle.weight
    claims += _slippage_claims(study)
    claims += _optimum_claims(results)
    claims += _driving_claims(results, weight)
    claims += _braking_claims(results, study)
    claims += _slope_claims(results)
    claims += _sinkage_claims(results, study)
    claims += _model_claims(results, weight)
    return claims


def _slippage_claims(study: Study) -> list[Claim]:
    """Conclusions 1 and 2: slippage from zero at the entry; pure rolling with three shear states."""
    model = study.front_model
    load = study.vehicle.weight / (2 * study.vehicle.wheels_per_axle)
    out = []
    if isinstance(model, AnalyticWheelModel):
        from terrasim.analytic import solve_towed_wheel, solve_wheel

        driving = solve_wheel(model.soil, model.wheel, load, 0.2, model.options).distribution(801)
        braking = solve_wheel(model.soil, model.wheel, load, -0.3, model.options).distribution(801)
        # distributions run from the exit (index 0) to the entry (last): moving from the entry inwards is reversed order
        rises = np.all(np.diff(driving.slippage[::-1]) >= -1e-15) and abs(driving.slippage[-1]) < 1e-12
        falls = np.all(np.diff(braking.slippage[::-1]) <= 1e-15) and abs(braking.slippage[-1]) < 1e-12
        out.append(Claim("slippage_from_entry", "conclusion 1: slippage rises (driving, i = 20 %) or falls (braking, "
                         "i = -30 %) steadily from zero at the entry angle", "rises / falls from 0",
                         f"rises: {rises}, falls: {falls}", "monotone from j(theta_f) = 0", bool(rises and falls)))
        towed = solve_towed_wheel(model.soil, model.wheel, np.array([load]), model.options)
        stress = towed.distribution(801)
        driven_torque = abs(solve_wheel(model.soil, model.wheel, load, 0.4, model.options).torque)
        three = stress.slippage.max() > 0 and stress.shear.max() > 0 > stress.shear.min()
        out.append(Claim("pure_rolling_three_states", "conclusion 2: in pure rolling Q = 0 from positive and negative "
                         "shear; the slippage has a positive peak", "Q = 0, j peaks > 0, tau changes sign",
                         f"skid {100 * towed.slip[0]:.2f} %, |Q| = {abs(towed.torque[0]):.1e} N m, "
                         f"j_max = {1e3 * stress.slippage.max():.2f} mm", "|Q| < 1e-6 of the driven torque",
                         bool(abs(towed.torque[0]) < 1e-6 * driven_torque and three)))
    return out


def _optimum_claims(results: PaperResults) -> list[Claim]:
    """Conclusions 3 and 4: e_opt of each layout."""
    out = []
    for layout, paper in PAPER_OPTIMUM.items():
        braking = layout.braking
        ours = (results.optimum_braking if braking else results.optimum_driving)[layout.value]
        passed = bool(np.isfinite(ours) and abs(ours - paper) <= ECCENTRICITY_TOLERANCE + 1e-9)
        what = "the largest |T_B-20| at beta = -pi/36" if braking else "the largest T_Dmax at beta = pi/36"
        note = ""
        if not passed and braking:
            table = results.tb20_vs_eccentricity
            rows = table[(table["layout"] == layout.value) & (table["eccentricity"].abs() <= STABLE_ECCENTRICITY + 1e-9)]
            lifted = rows[rows["status"] == "lift-off"]["eccentricity"]
            effort = _at(table, layout.value, "eccentricity", ours, "effective_braking_effort_N")
            note = (f"At skid -20 % our {layout.value} lifts its rear axle off for e <= {lifted.max():+.2f} "
                    f"(eq 9 moves 0.7 |T_B| onto the front axle, and |T_B-20| = {abs(effort) / 1e3:.2f} kN at "
                    f"e = {ours:+.2f} exceeds the {layout.value} rear axle load there); the largest braking effort with "
                    "both axles on the ground is at the lift-off boundary. docs/model.md §9.3: Muro's braking "
                    "efforts at e = -1/6 must have been below 2.5 kN, for a reason the paper does not show.")
        elif not passed:
            table = results.tdmax_vs_eccentricity
            at_paper = _at(table, layout.value, "eccentricity", paper, "max_tractive_effort_N")
            at_ours = _at(table, layout.value, "eccentricity", ours, "max_tractive_effort_N")
            note = (f"T_Dmax against e is flat near the optimum: {at_paper:.0f} N at the paper's e = {paper:+.2f} "
                    f"against {at_ours:.0f} N at ours ({100 * (at_ours - at_paper) / at_ours:.2f} % apart). The "
                    "optimum's position is sensitive to readings that move T_Dmax by a fraction of a per cent "
                    "(docs/model.md §9.9).")
        out.append(Claim(f"e_opt_{layout.value.lower()}", f"conclusion {4 if braking else 3}: optimum eccentricity "
                         f"of {layout.value} ({what}, H = 35 cm, within -1/6 <= e <= 1/6)", _fmt_e(paper),
                         _fmt_e(ours), f"+-{ECCENTRICITY_TOLERANCE}", passed, note))
    return out


def _driving_claims(results: PaperResults, weight: float) -> list[Claim]:
    table = results.tdmax_vs_eccentricity
    tdmax = {layout: _at(table, layout, "eccentricity", results.optimum_driving[layout], "max_tractive_effort_N")
             for layout in ("4WD", "RWD", "FWD")}
    ordered = tdmax["4WD"] > tdmax["RWD"] > tdmax["FWD"]
    out = [Claim("tdmax_order", "conclusion 5 / abstract: T_Dmax of 4WD > RWD > FWD (beta = pi/36, each at its e_opt)",
                 "4WD > RWD > FWD", " > ".join(f"{k} {v:.0f} N" for k, v in tdmax.items()), "strict order",
                 bool(ordered))]
    slope = results.tdmax_vs_slope
    wide = slope.pivot(index="slope_rad", columns="layout", values="max_tractive_effort_N")
    order_everywhere = bool(((wide["4WD"] > wide["RWD"]) & (wide["RWD"] > wide["FWD"])).all())
    out.append(Claim("tdmax_order_all_slopes", "Fig 17: the order 4WD > RWD > FWD holds at every slope 0..pi/12",
                     "4WD > RWD > FWD", f"holds at {int(((wide['4WD'] > wide['RWD']) & (wide['RWD'] > wide['FWD'])).sum())}"
                     f" of {len(wide)} slopes", "every slope", order_everywhere))
    at_paper = {layout: _at(table, layout, "eccentricity", PAPER_OPTIMUM[_layout(layout)], "max_tractive_effort_N")
                for layout in ("RWD", "FWD")}
    hardly = 0.0 < at_paper["RWD"] < 0.05 * weight and at_paper["FWD"] < 0.0
    out.append(Claim("rwd_hardly_fwd_cannot", "at beta = pi/36 pulling another vehicle, 'the RWD vehicle can hardly run "
                     "up the slope, and the FWD vehicle cannot climb'", "0 < T_Dmax(RWD) small; T_Dmax(FWD) < 0",
                     f"RWD {at_paper['RWD']:.0f} N, FWD {at_paper['FWD']:.0f} N", "0 < RWD < 0.05 W; FWD < 0",
                     bool(hardly)))
    return out


def _layout(name: str):
    from terrasim.vehicle.geometry import Layout

    return Layout(name)


def _braking_claims(results: PaperResults, study: Study) -> list[Claim]:
    table = results.tb20_vs_eccentricity
    tb20 = {layout: _at(table, layout, "eccentricity", results.optimum_braking[layout], "effective_braking_effort_N")
            for layout in ("4WB", "FWB", "RWB")}
    ordered = abs(tb20["4WB"]) > abs(tb20["FWB"]) > abs(tb20["RWB"])
    note = ("Compared at our e_opt (the largest |T_B-20| with both axles on the ground); at the paper's e = -1/6 4WB "
            "and FWB lift the rear axle off at -20 % skid.")
    return [Claim("tb20_order", "conclusion 6 / abstract: |T_B-20| of 4WB > FWB > RWB (beta = -pi/36, each at its e_opt)",
                  "4WB > FWB > RWB", " > ".join(f"{k} {abs(v):.0f} N" for k, v in tb20.items()), "strict order",
                  bool(ordered), note)]


def _slope_claims(results: PaperResults) -> list[Claim]:
    out = []
    for layout, paper in PAPER_BETA_MAX.items():
        ours = results.beta_max_paper_optimum[layout]
        error = abs(ours - paper) / paper if np.isfinite(ours) else np.inf
        note = ""
        if error > BETA_MAX_TOLERANCE:
            note = (f"{100 * error:.0f} % above the paper. The rear wheel loads the front wheel's rut as fresh soil "
                    "(reading R1, docs/model.md §6.7); Table 1's rear column barely matters there, and a compaction "
                    "memory (R2) would move FWD further away (docs/model.md §9.6); we keep R1 and report the "
                    "difference.")
        ours_at_ours = results.beta_max_our_optimum[layout]
        out.append(Claim(f"beta_max_{layout.lower()}", f"conclusion 9 / abstract: the steepest slope {layout} can climb "
                         f"(T_Dmax = 0) at e_opt = {_fmt_e(PAPER_OPTIMUM[_layout(layout)])}, H = 35 cm",
                         f"{paper / PI:.3f} pi", f"{ours / PI:.4f} pi (at our e_opt: {ours_at_ours / PI:.4f} pi)",
                         f"{100 * BETA_MAX_TOLERANCE:.0f} %", bool(error <= BETA_MAX_TOLERANCE), note))
    slope = results.tdmax_vs_slope
    falls = all(np.all(np.diff(_curve(slope, layout, "slope_rad", "max_tractive_effort_N")[1]) < 0)
                for layout in ("4WD", "RWD", "FWD"))
    out.append(Claim("tdmax_falls_with_slope", "Fig 17: T_Dmax decreases as the slope steepens (all three layouts)",
                     "decreasing", "decreasing" if falls else "not monotone", "strictly decreasing", bool(falls)))
    braking = results.tb20_vs_slope_our_optimum
    details, falls_all = [], True
    for layout in ("4WB", "FWB", "RWB"):
        beta, effort = _curve(braking, layout, "slope_rad", "effective_braking_effort_N")
        magnitude_falls = bool(np.all(np.diff(np.abs(effort)[np.argsort(-np.abs(beta))]) > 0)) if len(beta) > 1 else False
        falls_all &= magnitude_falls
        details.append(f"{layout} {abs(effort[0]) / 1e3:.2f} kN at {beta[0] / PI:+.3f}pi .. {abs(effort[-1]) / 1e3:.2f} kN "
                       f"at {beta[-1] / PI:+.3f}pi ({len(beta)} solved slopes)")
    out.append(Claim("tb20_falls_with_slope", "conclusion 10 / abstract: |T_B-20| of 4WB, FWB and RWB decreases as |beta| "
                     "grows", "decreasing", "; ".join(details), "strictly decreasing over the solved slopes",
                     bool(falls_all), "At our braking e_opt; 4WB and FWB lift the rear axle off at gentle slopes there."))
    return out


def _sinkage_claims(results: PaperResults, study: Study) -> list[Claim]:
    driving, braking = results.traction_vs_slip, results.braking_vs_skid
    out = []
    rises = all(np.all(np.diff(_curve(driving, layout, "slip", "total_sinkage_m")[1]) > 0) for layout in ("4WD", "RWD", "FWD"))
    out.append(Claim("sinkage_rises_with_slip", "conclusion 7: total sinkage of 4WD, RWD, FWD increases with slip",
                     "increasing", "increasing" if rises else "not monotone", "strictly increasing on 0..40 %", bool(rises)))
    wide = driving.pivot(index="slip", columns="layout", values="total_sinkage_m")[["4WD", "RWD", "FWD"]]
    spread = float(((wide.max(axis=1) - wide.min(axis=1)) / wide.mean(axis=1)).max())
    out.append(Claim("sinkage_nearly_equal", "conclusion 7: total sinkages of the three driving layouts are almost the "
                     "same ('due to the same vehicle weight')", "almost equal", f"largest spread {100 * spread:.1f} % "
                     f"of their mean", f"< {100 * NEARLY_EQUAL:.0f} %", bool(spread < NEARLY_EQUAL)))
    sf_rwd = _curve(driving, "RWD", "slip", "sinkage_front_m")[1]
    sr_fwd = _curve(driving, "FWD", "slip", "sinkage_rear_m")[1]
    sr_4wd = _curve(driving, "4WD", "slip", "sinkage_rear_m")[1]
    out.append(Claim("sf_rwd_does_not_increase", "Fig 9: s_f of RWD does not increase with slip (front wheel towed)",
                     "not increasing", f"{100 * sf_rwd[0]:.2f} -> {100 * sf_rwd[-1]:.2f} cm", "non-increasing",
                     bool(np.all(np.diff(sf_rwd) <= 0))))
    ratio = float(np.ptp(sr_fwd) / np.ptp(sr_4wd))
    out.append(Claim("sr_fwd_does_not_change", "Fig 10: s_r of FWD does not change with slip (rear wheel towed)",
                     "constant", f"{100 * sr_fwd.min():.2f}..{100 * sr_fwd.max():.2f} cm; range {ratio:.2f} x that of 4WD",
                     "range < 0.3 x that of a driven rear wheel (4WD)", bool(ratio < 0.3)))
    rises_front = all(np.all(np.diff(_curve(driving[driving["slip"] >= 0.1 - 1e-9], layout, "slip", "sinkage_front_m")[1]) > 0)
                      for layout in ("4WD", "FWD"))
    out.append(Claim("sf_4wd_fwd_rise", "Fig 9: s_f of 4WD and FWD increase with slip", "increasing",
                     "increasing on 10..40 %" if rises_front else "not monotone", "strictly increasing on 10..40 %",
                     bool(rises_front), "Below 10 % slip the 4WD front wheel first rises slightly as the growing pull "
                     "moves load to the rear axle (eq 9)."))
    rises_rear = all(np.all(np.diff(_curve(driving, layout, "slip", "sinkage_rear_m")[1]) > 0) for layout in ("4WD", "RWD"))
    out.append(Claim("sr_4wd_rwd_rise", "Fig 10: s_r of 4WD and RWD increase with slip", "increasing",
                     "increasing" if rises_rear else "not monotone", "strictly increasing on 0..40 %", bool(rises_rear)))
    grows, solved = [], []
    for layout in ("4WB", "FWB"):
        skid, sinkage = _curve(braking[braking["slip"] <= -0.2 + 1e-9], layout, "slip", "total_sinkage_m")
        solved.append(len(skid))
        grows.append(len(skid) > 1 and bool(np.all(np.diff(sinkage[np.argsort(-skid)]) > 0)))
    note = ""
    if not all(grows):
        rearward = studies.effort_curves(study, ["4WB", "FWB"], -PAPER_SLOPE, -np.array([0.2, 0.3, 0.4]),
                                         eccentricity=STABLE_ECCENTRICITY)
        trend = [bool(rows["status"].eq(STATUS_OK).all() and np.all(np.diff(
            rows.sort_values("slip", ascending=False)["total_sinkage_m"]) > 0))
            for _, rows in rearward.groupby("layout", sort=False)]
        note = (f"At the paper's e_opt = -1/6 both lift the rear axle off before -20 % skid ({solved[0]} and "
                f"{solved[1]} states solved there), so the trend cannot be read at e_opt. At e = +1/6, where both axles "
                f"stay down to -40 %, the total sinkage {'does' if all(trend) else 'does not'} increase from -20 to "
                f"-40 % (4WB {trend[0]}, FWB {trend[1]}; docs/model.md §9.3).")
    out.append(Claim("sinkage_4wb_fwb_rise_with_skid", "conclusion 8 / Fig 16: total sinkage of 4WB and FWB increases "
                     "with skid beyond -20 %", "increasing", f"4WB {grows[0]}, FWB {grows[1]} (solved skids beyond "
                     f"-20 %: {solved[0]}, {solved[1]})", "strictly increasing with |skid| on -20..-40 %", all(grows),
                     note))
    skid, sinkage = _curve(braking, "RWB", "slip", "total_sinkage_m")
    window = skid <= -0.1 + 1e-9
    variation = float(np.ptp(sinkage[window]) / np.mean(sinkage[window]))
    note = ""
    if variation >= INSENSITIVE:
        dry = dataclasses.replace(study, front_model=AnalyticWheelModel(study.front_model.soil, study.front_model.wheel,
                                                                         WheelOptions(slip_sinkage=False)),
                                  rear_model=AnalyticWheelModel(study.rear_model.soil, study.rear_model.wheel,
                                                                WheelOptions(slip_sinkage=False)))
        check = studies.effort_curves(dry, ["RWB"], -PAPER_SLOPE, -np.array([0.1, 0.2, 0.3, 0.4]))
        dry_variation = float(np.ptp(check["total_sinkage_m"]) / check["total_sinkage_m"].mean())
        note = (f"Our RWB rear wheel is braked, and the slip sinkage s_s = c0 sigma^c1 |j|^c2 (reading SS1, applied to "
                f"|j| in braking) grows with |skid|. Without slip sinkage the RWB total sinkage varies by only "
                f"{100 * dry_variation:.1f} % over -10..-40 %: the paper's slip sinkage evidently does not act in braking "
                "the way SS1 assumes (docs/model.md §5.10, §9.4).")
    out.append(Claim("sinkage_rwb_insensitive", "conclusion 8: total sinkage of RWB does not vary with skid",
                     "constant", f"{100 * sinkage[window].min():.2f}..{100 * sinkage[window].max():.2f} cm over -10..-40 %"
                     f" ({100 * variation:.0f} %)", f"range < {100 * INSENSITIVE:.0f} % of the mean",
                     bool(variation < INSENSITIVE), note))
    return out


def _model_claims(results: PaperResults, weight: float) -> list[Claim]:
    height = results.pull_height_effect
    ranges = {layout: float(np.ptp(rows["max_tractive_effort_N"])) for layout, rows in height.groupby("layout", sort=False)}
    worst = max(ranges.values())
    out = [Claim("pull_height_insensitive", "introduction / ref [2]: the effect of the application height H (0-60 cm) "
                 "on T_Dmax is insensitive", "insensitive", ", ".join(f"{k} {v:.0f} N" for k, v in ranges.items()),
                 f"range < {100 * H_INSENSITIVE:.0f} % of W ({H_INSENSITIVE * weight:.0f} N)",
                 bool(worst < H_INSENSITIVE * weight))]
    residuals = pd.concat([t["moment_residual"] for t in (results.traction_vs_slip, results.braking_vs_skid,
                                                          results.tb20_vs_eccentricity, results.tb20_vs_slope)
                           if "moment_residual" in t]).abs()
    out.append(Claim("equilibrium_residuals", "every solved state balances: moment residual of eq 9 / 26 (axle loads sum "
                     "to W cos(beta) by construction)", "0", f"max {residuals.max():.1e} of W D", "< 1e-8 of W D",
                     bool(residuals.max() < 1e-8)))
    return out


def claims_table(claims: list[Claim]) -> pd.DataFrame:
    """claims.csv: claim, description, paper_value, our_value, tolerance, passed (and the note)."""
    return pd.DataFrame([dataclasses.asdict(c) for c in claims])[
        ["claim", "description", "paper_value", "our_value", "tolerance", "passed", "note"]
    ]
