"""Particle-steps per second of the particle soil (MLS-MPM sand, ``terrasim.particles``) per backend and device: the
issue's bin (1 m x 0.3 m x 0.15 m of sand) with the paper's wheel (R 0.15 m, B 0.10 m, 1470 N, slip 0.2) driving
through it, at the given lattice spacings and particles per cell. Each case is compiled and warmed up (the settled
bin, the wheel in contact), then ``steps`` steps are timed between two synchronisations; also the time one slip point
of 2 s simulated would take at that rate (the issue's target: < 5 minutes at 5 mm).

With ``--rig DISTANCE`` each case also runs the whole rig job in the same bin (``run_particle_wheel``: settle,
lower, drive DISTANCE, with the host's checks between chunks and the records), its particle-steps per second beside
the step's own, and their ratio: what a user's run gets of the kernels' rate. With ``--checkpoint`` each case also
writes its state after the timed steps as a rig's checkpoint (``RunKeeper.save``: uncompressed) and the same arrays
through zlib, their seconds and sizes side by side.

Usage: python -m benchmarks.particles [--backends warp,taichi] [--devices cpu|cuda:0] [--cells 0.005,0.0025]
       [--per-cell 8,4] [--steps 200] [--cohesion 10000] [--rig 0.02] [--checkpoint]
       python -m benchmarks particles [--quick]   (the suite table: 2 cm and 1 cm cells, 8 a cell)
Taichi holds one device per process: run cpu and cuda in separate calls.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

BIN = (1.0, 0.3, 0.15)
PER_CELL = {8: 2, 1: 1, 27: 3, 4: (2, 2, 1)}  # particles a cell -> particles along each axis (4: 2 x 2 x 1)
SIMULATED = 2.0  # s: one slip point of the paper's wheel, the target


def case(backend_name: str, device: str, cell: float, per_cell: int, steps: int, cohesion: float,
         checkpoint: bool = False) -> dict:
    from terrasim.particles import layout as L
    from terrasim.particles.backends import get_particle_backend
    from terrasim.particles.material import SandMaterial
    from terrasim.particles.model import seed_box
    from terrasim.particles.rig import body_fields, prepare_particle_wheel
    from terrasim.particles.simulation import ParticleRun
    from terrasim.particles.wheel import ParticleWheel

    wheel = ParticleWheel(slip=0.2)
    setup = prepare_particle_wheel(wheel, SandMaterial(cohesion=cohesion), cell, BIN, distance=0.5,
                                   particles_per_axis=PER_CELL[per_cell])
    model, lattice = setup.model, setup.model.lattice
    position = seed_box(lattice.inner_low, lattice.inner_low + np.array(BIN), cell, PER_CELL[per_cell])
    backend = get_particle_backend(backend_name, device)
    model.check_fits(position.shape[0], _memory(backend))
    run = ParticleRun(backend, model, position)
    surface = BIN[2]
    run.set_body(0, **body_fields(wheel.body((setup.margin + wheel.radius, 0.5 * BIN[1], surface + wheel.radius
                                                - 0.01), cell, rolling=True, load_share=1.0)))
    run.set_damping(0.0)
    started = time.perf_counter()
    run.run(20)  # compiles on the first call, then warms the caches
    backend.synchronize()
    warm_up = time.perf_counter() - started
    started = time.perf_counter()
    records = run.run(steps)
    backend.synchronize()
    seconds = time.perf_counter() - started
    rate = position.shape[0] * steps / seconds
    slip_point = SIMULATED / model.dt * seconds / steps
    saved = checkpoint_times(run) if checkpoint else {}
    return {"suite": "particles", "backend": backend_name, "device": device, "cell [mm]": 1e3 * cell,
            "per cell": per_cell, "particles": int(position.shape[0]), "nodes": int(np.prod(lattice.shape)),
            "dt [us]": 1e6 * model.dt, "steps": steps, "ms/step": 1e3 * seconds / steps,
            "particle-steps/s": rate, "2 s slip point [min]": slip_point / 60.0,
            "compile+warm-up [s]": warm_up,
            "wheel in contact: F_z [N]": float(records[:, 0, L.RECORD_FORCE_X + 2].mean()), **saved}


def checkpoint_times(run) -> dict:
    """Seconds and megabytes of ``run``'s state written as a rig's checkpoint (uncompressed) and through zlib."""
    import os
    import tempfile
    from pathlib import Path

    from terrasim import RunKeeper, io

    with tempfile.TemporaryDirectory() as folder:
        keeper = RunKeeper(Path(folder) / "checkpoint.npz", 0.0)
        keeper.start({})
        started = time.perf_counter()
        keeper.save(run, None)
        plain = time.perf_counter() - started
        arrays = {name.replace(".", "_"): value for name, value in run.snapshot().items()}
        started = time.perf_counter()
        io.write_npz(Path(folder) / "zlib.npz", **arrays)
        zipped = time.perf_counter() - started
        sizes = [os.path.getsize(Path(folder) / name) / 1e6 for name in ("checkpoint.npz", "zlib.npz")]
    return {"checkpoint [s]": plain, "checkpoint [MB]": sizes[0], "zlib [s]": zipped, "zlib [MB]": sizes[1]}


def rig_case(row: dict, distance: float, cohesion: float) -> dict:
    """``row`` (a ``case``) with the whole rig run's rate over ``distance`` in the same bin and lattice."""
    from terrasim.particles.material import SandMaterial
    from terrasim.particles.rig import run_particle_wheel
    from terrasim.particles.wheel import ParticleWheel

    result = run_particle_wheel(ParticleWheel(slip=0.2), SandMaterial(cohesion=cohesion), row["cell [mm]"] / 1e3,
                                BIN, distance, particles_per_axis=PER_CELL[row["per cell"]],
                                backend=row["backend"], device=row["device"])
    rate = result.summary["particle_steps_per_s"]
    return {**row, "rig run [s]": result.summary["wall_time_s"], "rig particle-steps/s": rate,
            "rig / step": rate / row["particle-steps/s"]}


def _memory(backend) -> float | None:
    """The device's memory [bytes] for the fit check (None on the CPU: the host's is not checked)."""
    from terrasim.kernels.memory import device_memory_of

    return device_memory_of(backend.device)


def run(quick: bool = False, names=("warp", "taichi"), devices=("cpu",)) -> list[dict]:
    """The suite table's rows: 2 cm (and, unless ``quick``, 1 cm) cells, 8 particles a cell."""
    cells = (0.02,) if quick else (0.02, 0.01)
    rows = []
    for name in names:
        for device in devices:
            for cell in cells:
                rows.append(case(name, device, cell, 8, 20 if quick else 100, 10.0e3))
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.particles", description=__doc__.splitlines()[0])
    parser.add_argument("--backends", default="warp,taichi")
    parser.add_argument("--devices", default="cpu")
    parser.add_argument("--cells", default="0.005,0.0025", help="lattice spacings [m]")
    parser.add_argument("--per-cell", default="8,4", help="particles a cell: " + ", ".join(map(str, PER_CELL)))
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--cohesion", type=float, default=10.0e3, help="[Pa] (carries the 1470 N wheel)")
    parser.add_argument("--rig", type=float, default=None, metavar="DISTANCE",
                        help="also time the whole rig run over DISTANCE [m] in the same bin")
    parser.add_argument("--checkpoint", action="store_true",
                        help="also time the state's checkpoint, uncompressed beside zlib")
    args = parser.parse_args(argv)
    from benchmarks.__main__ import print_table

    rows = []
    for name in args.backends.split(","):
        for device in args.devices.split(","):
            for cell in (float(c) for c in args.cells.split(",")):
                for per_cell in (int(p) for p in args.per_cell.split(",")):
                    row = case(name, device, cell, per_cell, args.steps, args.cohesion, args.checkpoint)
                    print(f"{name} {device} h = {1e3 * cell:g} mm, {per_cell} a cell: {row['particles']} particles, "
                          f"{row['ms/step']:.2f} ms a step, {row['particle-steps/s']:.3g} particle-steps/s, "
                          f"2 s slip point in {row['2 s slip point [min]']:.1f} min", flush=True)
                    if args.rig is not None:
                        row = rig_case(row, args.rig, args.cohesion)
                        print(f"  the rig run over {args.rig:g} m: {row['rig run [s]']:.1f} s, "
                              f"{row['rig particle-steps/s']:.3g} particle-steps/s ({row['rig / step']:.2f} of the "
                              "step's)", flush=True)
                    rows.append(row)
    print_table(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
