"""The paper's derived quantities from a sweep's table: T_Dmax (best effort over the slip axis), e_opt (the
eccentricity with the largest T_Dmax within the stability range) and beta_max (the slope where T_Dmax reaches zero,
interpolated linearly between swept slopes). Computed per model, so grid and analytic sit side by side."""

from __future__ import annotations

import numpy as np
import pandas as pd

from terrasim.vehicle.equilibrium import STATUS_OK
from terrasim.vehicle.geometry import STABLE_ECCENTRICITY

KEYS = ("model", "layout", "weight", "cell_size", "backend", "soil_mode", "samples")


def _efforts(results: pd.DataFrame) -> pd.DataFrame:
    rows = results[(results["output"] == "effort") & (results["status"] == STATUS_OK)]
    return rows.rename(columns={"value": "effort"})


def _group_columns(table: pd.DataFrame, drop: tuple[str, ...]) -> list[str]:
    axes = [c for c in table.columns if c in KEYS or c.startswith("soil.") or c in ("eccentricity", "pull_height",
                                                                                      "slope", "slip", "load")]
    return [c for c in axes if c not in drop]


def tdmax(results: pd.DataFrame) -> pd.DataFrame:
    """T_Dmax and the slip where it occurs, for each combination of the other axes (driving layouts)."""
    efforts = _efforts(results)
    efforts = efforts[~efforts["layout"].str.endswith("B")]
    if efforts.empty:
        return pd.DataFrame()
    columns = _group_columns(efforts, ("slip",))
    best = efforts.loc[efforts.groupby(columns, dropna=False)["effort"].idxmax()]
    return best[columns + ["slip", "effort"]].rename(columns={"effort": "max_tractive_effort_N", "slip": "slip_at_max"})


def e_opt(table_tdmax: pd.DataFrame) -> pd.DataFrame:
    if table_tdmax.empty or "eccentricity" not in table_tdmax:
        return pd.DataFrame()
    stable = table_tdmax[table_tdmax["eccentricity"].abs() <= STABLE_ECCENTRICITY + 1e-9]
    columns = _group_columns(stable, ("eccentricity", "slip"))
    best = stable.loc[stable.groupby(columns, dropna=False)["max_tractive_effort_N"].idxmax()]
    return best[columns + ["eccentricity", "max_tractive_effort_N"]].rename(columns={"eccentricity": "e_opt"})


def beta_max(table_tdmax: pd.DataFrame) -> pd.DataFrame:
    if table_tdmax.empty or "slope" not in table_tdmax:
        return pd.DataFrame()
    columns = _group_columns(table_tdmax, ("slope", "slip"))
    rows = []
    for key, group in table_tdmax.groupby(columns, dropna=False):
        group = group.sort_values("slope")
        beta, effort = group["slope"].to_numpy(), group["max_tractive_effort_N"].to_numpy()
        crossing = np.flatnonzero((effort[:-1] > 0.0) & (effort[1:] <= 0.0))
        value, note = np.nan, ""
        if len(crossing):
            k = crossing[0]
            value = beta[k] + (beta[k + 1] - beta[k]) * effort[k] / (effort[k] - effort[k + 1])
        elif np.all(effort > 0.0):
            note = f"T_Dmax > 0 on every slope swept: beta_max lies above {beta.max():.4g} rad"
        elif np.all(effort <= 0.0):
            note = f"T_Dmax <= 0 on every slope swept: beta_max lies below {beta.min():.4g} rad"
        else:
            note = "T_Dmax does not fall through 0 with the slope (no equilibrium, or it rises again)"
        rows.append({**dict(zip(columns, key if isinstance(key, tuple) else (key,))), "beta_max": value,
                     "note": note})
    return pd.DataFrame(rows)


def derive(results: pd.DataFrame, wanted) -> dict[str, pd.DataFrame]:
    out = {}
    if not wanted:
        return out
    best = tdmax(results)
    if "tdmax" in wanted or "e_opt" in wanted or "beta_max" in wanted:
        out["tdmax"] = best
    if "e_opt" in wanted:
        out["e_opt"] = e_opt(best)
    if "beta_max" in wanted:
        out["beta_max"] = beta_max(best)
    return out
