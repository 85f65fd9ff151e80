"""Figs 7-18 from the study tables, written as fig07.png ... fig18.png."""

from __future__ import annotations

from pathlib import Path

from terrasim import io
from terrasim.paper.studies import PaperResults
from terrasim.plots import paper as plots

DRIVE = "beta = pi/36 rad, H = 35 cm"
BRAKE = "beta = -pi/36 rad, H = 35 cm"


def write_figures(folder: Path, results: PaperResults) -> list[Path]:
    """Draw every figure; returns the paths written."""
    return [io.save_figure(folder / name, figure) for name, figure in draw_figures(results).items()]


def draw_figures(results: PaperResults) -> dict:
    """Every figure (Matplotlib ``Figure``) under its file name; the caller saves or closes them."""
    r = results
    figures = {
        "fig07.png": plots.effort_vs_eccentricity(
            r.tdmax_vs_eccentricity, "max_tractive_effort_N",
            f"Fig 7. T_Dmax against eccentricity e\n{DRIVE}",
            "T_Dmax (kN)", (-1.2, 1.0)),
        "fig08.png": plots.quantity_vs_slip(
            r.traction_vs_slip, "effective_tractive_effort_N",
            f"Fig 8. Effective tractive effort T_D against slip\n{DRIVE}, e = e_opt", "T_D (kN)",
            scale=1e-3, braking=False, ylim=(-3.0, 1.0)),
        "fig09.png": plots.quantity_vs_slip(
            r.traction_vs_slip, "sinkage_front_m", f"Fig 9. Sinkage of the front wheel s_f\n{DRIVE}, e = e_opt",
            "s_f (cm)", scale=100.0, braking=False, ylim=(0.0, 6.0), downward=True),
        "fig10.png": plots.quantity_vs_slip(
            r.traction_vs_slip, "sinkage_rear_m", f"Fig 10. Sinkage of the rear wheel s_r\n{DRIVE}, e = e_opt",
            "s_r (cm)", scale=100.0, braking=False, ylim=(0.0, 6.0), downward=True),
        "fig11.png": plots.quantity_vs_slip(
            r.traction_vs_slip, "total_sinkage_m", f"Fig 11. Total sinkage of the vehicle s\n{DRIVE}, e = e_opt",
            "s (cm)", scale=100.0, braking=False, ylim=(0.0, 7.0), downward=True),
        "fig12.png": plots.effort_vs_eccentricity(
            r.tb20_vs_eccentricity, "effective_braking_effort_N",
            f"Fig 12. T_B-20 (braking effort at skid -20 %) against e\n{BRAKE}",
            "T_B-20 (kN)", (-3.5, 0.5)),
        "fig13.png": plots.quantity_vs_slip(
            r.braking_vs_skid, "effective_braking_effort_N",
            f"Fig 13. Effective braking effort T_B against skid\n{BRAKE}, e = e_opt", "T_B (kN)",
            scale=1e-3, braking=True, ylim=(-3.5, 1.0)),
        "fig14.png": plots.quantity_vs_slip(
            r.braking_vs_skid, "sinkage_front_m", f"Fig 14. Sinkage of the front wheel s_f\n{BRAKE}, e = e_opt",
            "s_f (cm)", scale=100.0, braking=True, ylim=(0.0, 6.0), downward=True),
        "fig15.png": plots.quantity_vs_slip(
            r.braking_vs_skid, "sinkage_rear_m", f"Fig 15. Sinkage of the rear wheel s_r\n{BRAKE}, e = e_opt",
            "s_r (cm)", scale=100.0, braking=True, ylim=(0.0, 6.0), downward=True),
        "fig16.png": plots.quantity_vs_slip(
            r.braking_vs_skid, "total_sinkage_m", f"Fig 16. Total sinkage of the vehicle s\n{BRAKE}, e = e_opt",
            "s (cm)", scale=100.0, braking=True, ylim=(0.0, 7.0), downward=True),
        "fig17.png": plots.effort_vs_slope(
            r.tdmax_vs_slope, "max_tractive_effort_N",
            "Fig 17. T_Dmax against slope angle beta\nH = 35 cm, e = e_opt; dots: beta_max",
            "T_Dmax (kN)", braking=False, ylim=(-2.0, 1.0), beta_max=r.beta_max_paper_optimum),
        "fig18.png": plots.effort_vs_slope(
            r.tb20_vs_slope, "effective_braking_effort_N",
            "Fig 18. T_B-20 against slope angle beta\nH = 35 cm, e = e_opt; dash-dot: at our e_opt, where the paper's "
            "has no equilibrium", "T_B-20 (kN)", braking=True, ylim=(-3.5, 0.5), ours=r.tb20_vs_slope_our_optimum),
    }
    return figures


__all__ = ["draw_figures", "write_figures"]
