"""The user's main job, timed end to end: a 2 m traverse at 5 mm of each of the paper's layouts (the shipped
``muro1997-*`` scenes), one world on each device, and batches of rough-terrain worlds (64, 1024 and 4096 on a GPU,
16 on the CPU), stepping together. Prints steps per second, world-steps per second, the ratio to the single-world
CPU run of the same call, Newton rounds and robust host solves per step, and where a batch's time goes by stage
(the device waited for after each stage: ``BatchTraverse(profile=True)``). Beside the defaults, in the same call:
the 4WD world and the first batch with the per-world procedures in NumPy on the host (``on_device=False``) and, for
Warp, without captured graphs (``capture_graphs=false``), each with its ratio to the default row. Each device first
runs a short traverse untimed (the kernels' compile). Each row is also printed to stderr as it ends (a run cut off
keeps them).

    python -m benchmarks traverse [--devices cuda:0,cpu] [--quick]
"""

from __future__ import annotations

import sys
import time

LAYOUTS = ("4wd", "rwd", "fwd", "4wb", "rwb", "fwb")
BATCHES = {"cpu": (16,), "cuda": (64, 1024, 4096)}
ROUGH = 'terrain.roughness={kind="gaussian", rms=0.002, correlation_length=0.05}'  # 2 mm RMS, 5 cm long


def _scene(layout: str, distance: float, seed: int | None = None):
    from terrasim.scene.scene import load_scene

    overrides = [f"run.distance={distance}", "terrain.cell_size=0.005", "run.frame_every=100000"]
    if seed is not None:
        overrides += [ROUGH, f"terrain.seed={seed}"]
    return load_scene(f"muro1997-{layout}", overrides)


def _timed(scenes, backend, profile: bool = False, on_device: bool | None = None):
    from terrasim.simulation.batch import BatchTraverse

    batch = BatchTraverse(scenes, backend, frames_for=(), profile=profile, on_device=on_device)
    started = time.perf_counter()
    steps = 0
    while not batch.done:
        batch.step()
        steps += 1
    seconds = time.perf_counter() - started
    return batch, steps, seconds


def _variants(name: str, device: str):
    """The rows' alternatives to the defaults: (label, on_device, schedule fields replaced)."""
    yield "host procedures (NumPy)", False, {}
    if name == "warp" and device.startswith("cuda"):
        yield "no captured graphs", None, {"capture_graphs": False}


def run(quick: bool = False, names=("warp",), devices=("cpu",)) -> list[dict]:
    import dataclasses

    from terrasim.kernels.registry import get_backend

    distance = 0.5 if quick else 2.0
    rows = []
    for name in names:
        for device in devices:
            backend = get_backend(name, device)
            kind = "cuda" if device.startswith("cuda") else "cpu"
            _timed([_scene("4wd", 0.05)], backend)  # the compile, untimed
            for layout in LAYOUTS:
                batch, steps, seconds = _timed([_scene(layout, distance)], backend)
                rows.append(_row(f"{layout.upper()}, 1 world, {distance:g} m at 5 mm", name, device, 1, batch, steps,
                                 seconds, layout=layout))
            first = BATCHES[kind][0]
            cases = [("4WD, 1 world", [_scene("4wd", distance)], rows[-len(LAYOUTS)]),
                     (f"{first} worlds", [_scene(LAYOUTS[k % len(LAYOUTS)], distance, seed=k) for k in range(first)],
                      None)]
            for worlds in BATCHES[kind][:1] if quick else BATCHES[kind]:
                scenes = [_scene(LAYOUTS[k % len(LAYOUTS)], distance, seed=k) for k in range(worlds)]
                batch, steps, seconds = _timed(scenes, backend)
                row = _row(f"{worlds} worlds (all six layouts, rough ground), {distance:g} m at 5 mm", name, device,
                           worlds, batch, steps, seconds, layout="4wd")
                if worlds == first:
                    cases[1] = (*cases[1][:2], row)
                profiled, profiled_steps, _ = _timed(scenes[: max(1, worlds // 4)], backend, profile=True)
                total = sum(profiled.timings.values())
                row["time by stage (profiled, a quarter of the worlds)"] = ", ".join(
                    f"{stage} {100 * t / total:.0f} % ({1e3 * t / profiled_steps:.2f} ms/step)"
                    for stage, t in sorted(profiled.timings.items(), key=lambda kv: -kv[1]))
                rows.append(row)
            for label, on_device, fields in _variants(name, device):
                varied = get_backend(name, device, dataclasses.replace(backend.schedule, **fields)) if fields \
                    else backend
                for case, scenes, default in cases:
                    batch, steps, seconds = _timed(scenes, varied, on_device=on_device)
                    row = _row(f"{case}, {distance:g} m at 5 mm: {label}", name, device, len(scenes), batch, steps,
                               seconds, layout="4wd")
                    row["x default"] = round(row["world-steps per s"] / default["world-steps per s"], 2)
                    rows.append(row)
    reference = {(row["backend"], row["layout"]): row["steps per s"] for row in rows
                 if row["device"] == "cpu" and row["worlds"] == 1 and "x default" not in row}
    for row in rows:  # the ratio to the single-world CPU run of the same layout (4WD for a batch) in this call
        cpu = reference.get((row["backend"], row.pop("layout")))
        row["x CPU 1 world"] = round(row["world-steps per s"] / cpu, 2) if cpu else None
    return rows


def _row(case, name, device, worlds, batch, steps, seconds, layout) -> dict:
    row = {"suite": "traverse", "case": case, "backend": name, "device": device, "worlds": worlds, "steps": steps,
           "seconds": round(seconds, 2), "steps per s": round(steps / seconds, 1),
           "world-steps per s": round(worlds * steps / seconds, 1), "rounds per step": round(batch.rounds / steps, 2),
           "host solves per step": round(batch.fallbacks / steps, 3), "layout": layout}
    print(f"traverse: {case}, {name} {device}: {row['steps per s']} steps/s, {row['world-steps per s']} "
          f"world-steps/s in {row['seconds']} s", file=sys.stderr, flush=True)
    return row
