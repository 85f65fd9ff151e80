"""Bulldozing in the batched traverse, written once against ``ops`` (the host traverse's rule,
``simulation/bulldozing.py``, for every world of a batch on its device): the share of a step's rut that is not
compaction goes onto berms beside the track and, its ``ahead`` share, onto the track ahead of the front wheel;
deposited soil raises the cell's reference surface too (``displaced`` falls by the same height), and a ledger per
world keeps the volumes.

Three stages a step, after the heights are kept (``keep_row``) and the ruts left:
1. ``bulldoze_column`` (a thread a world's grid column x): the column's rut volume (the heights' fall since they
   were kept, over its cells), its displaced share, the berm lift of its beside share on the column's berm cells
   (its own cells: no two threads write a cell), and what goes ahead (all of it where there is no room for a berm);
2. ``bulldoze_ahead`` (a thread a world): the columns' shares summed in order (the same bits every run), the ahead
   volume spread over the cells of the track within ``berm_width`` ahead of the front rim, the ledger.
Tables: ``bulldoze`` (a row a world: ``BULLDOZE_FIELDS``), ``shares`` (worlds x columns x ``SHARE_COUNT``),
``ledger`` (a row a world: ``LEDGER_FIELDS``, m^3), and the vehicle and motion tables of ``batch_step``.
"""

import types

from terrasim.kernels.physics import batch_step as B

BULLDOZE_FIELDS = ("enabled", "compaction_fraction", "ahead_fraction", "berm_width")
BULLDOZE_ENABLED, BULLDOZE_COMPACTION, BULLDOZE_AHEAD, BULLDOZE_BERM_WIDTH = range(len(BULLDOZE_FIELDS))
BULLDOZE_COUNT = len(BULLDOZE_FIELDS)
SHARE_REMOVED, SHARE_MOVED, SHARE_AHEAD = range(3)
SHARE_COUNT = 3
LEDGER_FIELDS = ("rut_removed", "displaced", "deposited")  # [m^3], as ``VolumeLedger``'s
LEDGER_REMOVED, LEDGER_DISPLACED, LEDGER_DEPOSITED = range(len(LEDGER_FIELDS))
LEDGER_COUNT = len(LEDGER_FIELDS)


def make_batch_bulldozing(ops) -> types.SimpleNamespace:
    @ops.func
    def on_berm(j: int, cell_size: float, track_y: float, half: float, berm_width: float) -> float:
        """1 where row j's centre lies on a berm: beyond the wheel's half width from the track, within a berm."""
        offset = ops.abs((ops.real(j) + 0.5) * cell_size - track_y)
        return ops.where(offset > half, ops.where(offset <= half + berm_width, 1.0, 0.0), 0.0)

    @ops.func
    def half_width(w: int, vehicle: ops.array2d_f) -> float:
        return 0.5 * ops.max(vehicle[w, B.VEHICLE_WIDTH_FRONT], vehicle[w, B.VEHICLE_WIDTH_REAR])

    @ops.func
    def keep_row(w: int, j: int, height_in: ops.array3d_f, count_x: int, kept_out: ops.array3d_f):
        """Row j of world w's heights, kept before the ruts (what the rut volume is measured from)."""
        for i in range(count_x):
            kept_out[w, j, i] = height_in[w, j, i]
        return 0

    @ops.func
    def bulldoze_column(w: int, i: int, cell_size: float, vehicle: ops.array2d_f, bulldoze: ops.array2d_f,
                        kept_in: ops.array3d_f, height_in: ops.array3d_f, displaced_in: ops.array3d_f, count_y: int,
                        height_out: ops.array3d_f, displaced_out: ops.array3d_f, shares_out: ops.array3d_f):
        """Column i of world w: its rut volume since ``kept``, the displaced share, the beside share lifted onto the
        column's berm cells (every cell of the column written: a lift of 0 off the berms), the rest ahead. In place
        (the same arrays as ``_in`` and ``_out``) or not: each cell is read before it is written."""
        area = cell_size * cell_size
        track_y, half = vehicle[w, B.VEHICLE_TRACK_Y], half_width(w, vehicle)
        berm_width = bulldoze[w, BULLDOZE_BERM_WIDTH]
        fall = float(0.0)
        berms = float(0.0)
        for j in range(count_y):
            fall += ops.max(kept_in[w, j, i] - height_in[w, j, i], 0.0)
            berms += on_berm(j, cell_size, track_y, half, berm_width)
        removed = fall * area * bulldoze[w, BULLDOZE_ENABLED]
        moved = (1.0 - bulldoze[w, BULLDOZE_COMPACTION]) * removed
        beside = (1.0 - bulldoze[w, BULLDOZE_AHEAD]) * moved
        room = ops.where(berms > 0.5, 1.0, 0.0)
        lift = room * beside / ops.max(berms * area, 1e-30)
        for j in range(count_y):
            raised = on_berm(j, cell_size, track_y, half, berm_width) * lift
            height_out[w, j, i] = height_in[w, j, i] + raised
            displaced_out[w, j, i] = displaced_in[w, j, i] - raised
        shares_out[w, i, SHARE_REMOVED] = removed
        shares_out[w, i, SHARE_MOVED] = moved
        shares_out[w, i, SHARE_AHEAD] = moved - room * beside  # no berm: all of it ahead
        return 0

    @ops.func
    def band_cell(i: int, j: int, cell_size: float, front_edge: float, berm_width: float, track_y: float,
                  half: float) -> float:
        """1 where cell (j, i) is on the track and its centre within berm_width ahead of the rim."""
        x = (ops.real(i) + 0.5) * cell_size
        y = (ops.real(j) + 0.5) * cell_size
        in_band = ops.where(x >= front_edge, ops.where(x < front_edge + berm_width, 1.0, 0.0), 0.0)
        on_track = ops.where(ops.abs(y - track_y) <= half, 1.0, 0.0)
        return in_band * on_track

    @ops.func
    def bulldoze_ahead(w: int, cell_size: float, vehicle: ops.array2d_f, bulldoze: ops.array2d_f,
                       motion_in: ops.array2d_f, ledger_in: ops.array2d_f, height_in: ops.array3d_f,
                       displaced_in: ops.array3d_f, shares_in: ops.array3d_f, count_y: int, count_x: int,
                       ledger_out: ops.array2d_f, height_out: ops.array3d_f, displaced_out: ops.array3d_f):
        """World w: its columns' shares in order; the ahead volume on the track's cells whose centres lie within
        ``berm_width`` ahead of the front rim (each such cell visited once: in place or not); the ledger (what went
        ahead counts as deposited only where such cells are)."""
        removed = float(0.0)
        moved = float(0.0)
        ahead = float(0.0)
        for i in range(shares_in.shape[1]):
            removed += shares_in[w, i, SHARE_REMOVED]
            moved += shares_in[w, i, SHARE_MOVED]
            ahead += shares_in[w, i, SHARE_AHEAD]
        area = cell_size * cell_size
        track_y, half = vehicle[w, B.VEHICLE_TRACK_Y], half_width(w, vehicle)
        berm_width = bulldoze[w, BULLDOZE_BERM_WIDTH]
        front_edge = motion_in[w, B.MOTION_FRONT_X] + vehicle[w, B.VEHICLE_RADIUS_FRONT]
        first_i = ops.max(ops.floor_index(front_edge / cell_size - 0.5), 0)
        first_j = ops.max(ops.floor_index((track_y - half) / cell_size - 0.5), 0)
        columns = ops.min(ops.floor_index(berm_width / cell_size) + 2, count_x - first_i)  # on the grid only
        rows = ops.min(ops.floor_index(2.0 * half / cell_size) + 2, count_y - first_j)
        cells = float(0.0)
        for a in range(columns):
            for b in range(rows):
                cells += band_cell(first_i + a, first_j + b, cell_size, front_edge, berm_width, track_y, half)
        lift = ops.where(cells > 0.5, ahead / ops.max(cells * area, 1e-30), 0.0)
        for a in range(columns):
            for b in range(rows):
                i = first_i + a
                j = first_j + b
                raised = band_cell(i, j, cell_size, front_edge, berm_width, track_y, half) * lift
                height_out[w, j, i] = height_in[w, j, i] + raised
                displaced_out[w, j, i] = displaced_in[w, j, i] - raised
        ledger_out[w, LEDGER_REMOVED] = ledger_in[w, LEDGER_REMOVED] + removed
        ledger_out[w, LEDGER_DISPLACED] = ledger_in[w, LEDGER_DISPLACED] + moved
        ledger_out[w, LEDGER_DEPOSITED] = ledger_in[w, LEDGER_DEPOSITED] + moved - ahead + ops.where(
            cells > 0.5, ahead, 0.0)
        return 0

    return types.SimpleNamespace(keep_row=keep_row, bulldoze_column=bulldoze_column, bulldoze_ahead=bulldoze_ahead)


__all__ = ["make_batch_bulldozing", "BULLDOZE_FIELDS", "BULLDOZE_COUNT", "SHARE_COUNT", "LEDGER_FIELDS",
           "LEDGER_COUNT"]
