"""The on-device wheel solve: each world's axle height bracketed and narrowed by multisection, never leaving the GPU.

Each round evaluates K candidate heights per world, evenly spaced inside its bracket, in one contact launch, and a
section kernel moves the bracket to the first pair of neighbours whose vertical balance changes sign: the bracket
shrinks K + 1 times a round, where bisection (K = 1) halves it. A small batch (one wheel: ~4000 cells) leaves most
of a GPU idle, so it takes K up to the schedule's ``section_candidates`` at no extra wall time per round: 6 rounds
instead of 22 bisections to float32 resolution. A large batch fills the GPU with its worlds and runs K = 1.

Candidates are laid out candidate-major (virtual world k W + w for candidate k of world w), so the kernels' rule of
reading per-world inputs at ``w % shape[0]`` finds world w's terrain, soil and state for every candidate.
"""

from __future__ import annotations

import math

import numpy as np

from terrasim.kernels import layout as L
from terrasim.kernels.backends.base import WheelBatch

def candidate_count(worlds: int, cells_per_world: int, schedule) -> int:
    """K for a batch: as many candidates as keep one round's launch within the schedule's ``section_cells``, 1 to
    its ``section_candidates`` (1 on a CPU: its cores are busy with one candidate already)."""
    return max(1, min(schedule.section_candidates, schedule.section_cells // max(worlds * cells_per_world, 1)))


def rounds_for(steps: int, candidates: int) -> int:
    """Rounds that narrow a bracket at least as far as ``steps`` bisections: (K + 1)^rounds >= 2^steps."""
    return max(1, math.ceil(steps / math.log2(candidates + 1)))


class DeviceSolver:
    """The axle heights at which each world's vertical balance holds on ``model`` in ``state``, after
    ``rounds_for(steps, K)`` rounds of multisection on the device. Arrays are kept between solves; ``solve`` copies
    the bracket table (loads and brackets) and the wheel table in, runs the rounds (``_run``, per backend) and copies
    the bracket table and the resultants out: two copies each way, whatever the batch (a copy is a launch of its own
    in Taichi)."""

    def __init__(self, backend, model, state, wheels: WheelBatch, angle_code: int, balance_code: int,
                 steps: int = 26, candidates: int | None = None):
        worlds, count_y, count_x = wheels.shape
        self.backend, self.model, self.state, self.steps = backend, model, state, steps
        self.codes = (angle_code, balance_code)
        self.worlds = worlds
        self.candidates = candidates or candidate_count(worlds, count_y * count_x, backend.schedule)
        count = worlds * self.candidates
        window = np.tile(backend.to_numpy(wheels.window), (self.candidates, 1))
        self.wheels = WheelBatch(table=backend.zeros((count, L.WHEEL_COLUMNS)),
                                 window=backend.from_numpy(window, integer=True), shape=(count, count_y, count_x),
                                 samples=wheels.samples)
        self.bracket = backend.zeros((worlds, L.BRACKET_COLUMNS))
        self.out = backend.zeros((count, L.CONTRIBUTION_COUNT))  # each evaluation overwrites it

    def _upload(self, load, low, high, table) -> None:
        backend, count = self.backend, self.candidates
        bracket = np.empty((self.worlds, L.BRACKET_COLUMNS))
        bracket[:, L.BRACKET_LOAD], bracket[:, L.BRACKET_LOW], bracket[:, L.BRACKET_HIGH] = load, low, high
        backend.assign(self.bracket, bracket)
        fractions = np.arange(1, count + 1) / (count + 1)  # candidate k at low + (k+1)/(K+1) of the bracket
        start = np.tile(table, (count, 1))
        start[:, L.WHEEL_AXLE_HEIGHT] = (low[None, :] + fractions[:, None] * (high - low)[None, :]).reshape(-1)
        backend.assign(self.wheels.table, start)

    def _round_launches(self, rounds: int):
        """(contact, section with last flag) for each round, then the contact at the answer."""
        for index in range(rounds):
            self.backend.launch_contact(self.model, self.state, self.wheels, self.out)
            self._launch_section(last=int(index == rounds - 1))
        self.backend.launch_contact(self.model, self.state, self.wheels, self.out)

    def _launch_section(self, last: int) -> None:
        """One section round (the backend's ``section_kernel``) over the worlds."""
        raise NotImplementedError

    def _run(self, rounds: int) -> None:
        """Run the rounds on the uploaded inputs."""
        self._round_launches(rounds)

    def solve(self, load: np.ndarray, low: np.ndarray, high: np.ndarray, table: np.ndarray, steps: int | None = None):
        """(axle heights, their resultants) after narrowing [low, high] as far as ``steps`` bisections would."""
        rounds = rounds_for(self.steps if steps is None else steps, self.candidates)
        self._upload(load, low, high, table)
        self._run(rounds)
        bracket = self.backend.to_numpy(self.bracket).astype(float)
        axle = 0.5 * (bracket[:, L.BRACKET_LOW] + bracket[:, L.BRACKET_HIGH])
        return axle, self.backend.to_numpy(self.out)[: self.worlds].astype(float)
