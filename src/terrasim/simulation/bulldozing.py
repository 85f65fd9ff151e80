"""Bulldozing (optional): the share of each step's rut that is not compaction is pushed onto berms beside the track
(and, optionally, ahead of the front wheel), conserving volume. The ledger reports the balance in the run summary.

Deposited soil raises the cell's reference surface too (``displaced`` < 0), so a later wheel compacts it from there.
This is the single traverse's update, on the host (NumPy) between steps (it touches a few columns per step); a
batched traverse runs the same rule on the device for all its worlds (``kernels/physics/batch_bulldozing.py``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from terrasim.kernels.terrain import TerrainState


@dataclasses.dataclass
class VolumeLedger:
    """Soil volumes of a run [m^3]: what left the ruts, what went on berms, and the balance at the end."""

    rut_removed: float = 0.0  # sum of each step's lowering of the track
    displaced: float = 0.0  # the non-compaction share of it
    deposited: float = 0.0  # put on berms and ahead
    enabled: bool = False
    final: dict = dataclasses.field(default_factory=dict)

    def close(self, height_initial: np.ndarray, height_final: np.ndarray, cell_size: float) -> None:
        area = cell_size * cell_size
        change = height_final - height_initial
        self.final = {"volume_below_initial_m3": float(-change[change < 0].sum() * area),
                      "volume_above_initial_m3": float(change[change > 0].sum() * area),
                      "net_volume_change_m3": float(change.sum() * area)}

    def summary(self) -> dict:
        out = dict(self.final)
        out["bulldozing"] = self.enabled
        if self.enabled:
            out.update({"rut_volume_m3": self.rut_removed, "displaced_volume_m3": self.displaced,
                        "deposited_volume_m3": self.deposited,
                        "compacted_volume_m3": self.rut_removed - self.displaced,
                        "balance_error_m3": self.deposited - self.displaced})
        return out


def redistribute(backend, model, before: TerrainState, after: TerrainState, spec, track_y: float, wheel_width: float,
                 front_edge: float, ledger: VolumeLedger) -> TerrainState:
    """Move the non-compacted share of this step's rut onto the berms (world 0); returns the new state."""
    ledger.enabled = True
    cell = model.cell_size
    area = cell * cell
    height = backend.to_numpy(after.height)[0].copy()
    displaced = backend.to_numpy(after.displaced)[0].copy()
    drop = np.clip(backend.to_numpy(before.height)[0] - height, 0.0, None)
    y = (np.arange(model.cell_count_y) + 0.5) * cell
    x = (np.arange(model.cell_count_x) + 0.5) * cell
    offset = np.abs(y - track_y)
    berm = (offset > 0.5 * wheel_width) & (offset <= 0.5 * wheel_width + spec.berm_width)
    removed = drop.sum(axis=0) * area  # per column along x
    moved = (1.0 - spec.compaction_fraction) * removed
    beside, ahead = (1.0 - spec.ahead_fraction) * moved, spec.ahead_fraction * moved.sum()
    if berm.any():
        lift = beside / (berm.sum() * area)
        height[berm, :] += lift[None, :]
        displaced[berm, :] -= lift[None, :]
    else:  # no room for a berm: everything goes ahead
        ahead += beside.sum()
    band = (x >= front_edge) & (x < front_edge + spec.berm_width)
    track = offset <= 0.5 * wheel_width
    if ahead > 0.0 and band.any() and track.any():
        lift = ahead / (band.sum() * track.sum() * area)
        height[np.ix_(track, band)] += lift
        displaced[np.ix_(track, band)] -= lift
    ledger.rut_removed += float(removed.sum())
    ledger.displaced += float(moved.sum())
    ledger.deposited += float(beside.sum() if berm.any() else 0.0) + float(ahead if band.any() and track.any() else 0.0)
    arrays = after.arrays()
    arrays["height"] = backend.from_numpy(height[None])
    arrays["displaced"] = backend.from_numpy(displaced[None])
    return TerrainState(**arrays)
