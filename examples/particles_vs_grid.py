"""The particle soil against the grid on one wheel: the paper's wheel (R 0.15 m, B 0.10 m) driven at a few slips
through MLS-MPM sand (``terrasim.run_particle_wheel``), and the same wheel in the grid's single-wheel rig
(``terrasim.run_wheel_rig``) and under Muro's analytic wheel (``terrasim.solve_wheel``): sinkage, drawbar pull and
torque against slip.

The two soils share their strength, Table 1's front soil's friction angle and a cohesion of 5 kPa (a cohesionless
sand of 23.5 deg does not carry the wheel in the bins this runs); the grid's bearing law is Table 1's k_c, k_phi, n,
while the particles' follows from their elastic modulus and plasticity. Nothing here calibrates one to the other,
so the figure shows how far apart an uncalibrated pair lies.

    python examples/particles_vs_grid.py [--out DIR] [--small] [--device cuda:0]
"""

import argparse
import dataclasses
from pathlib import Path

import numpy as np

import terrasim

COHESION = 5.0e3  # Pa
LOAD = 500.0  # N


def main(out: Path, small: bool = False, device: str = "cpu") -> Path:
    out.mkdir(parents=True, exist_ok=True)
    return _figure(out / "particles_vs_grid.png", compare(small, device))


def compare(small: bool = False, device: str = "cpu") -> dict:
    """Each model's steady sinkage [m], drawbar pull [N] and torque [N m] at its slips [-]."""
    front = terrasim.load_soil("front")
    soil = dataclasses.replace(front, name="front, c 5 kPa", cohesion=COHESION)
    wheel = terrasim.load_vehicle().front_wheel
    slips = np.array([0.2] if small else [0.1, 0.2, 0.3])
    sand = terrasim.SandMaterial(friction_angle=front.friction_angle, cohesion=COHESION)
    particles = []
    for slip in slips:
        rolled = terrasim.run_particle_wheel(
            terrasim.ParticleWheel(radius=wheel.radius, width=wheel.width, load=LOAD, speed=0.2, slip=float(slip)),
            sand, cell_size=0.02, bin_size=(0.42, 0.18, 0.08) if small else (0.5, 0.18, 0.08),
            distance=0.04 if small else 0.12, lower_time=0.06, device=device)
        particles.append([rolled.steady["sinkage"], rolled.steady["drawbar_pull"], rolled.steady["torque"]])
    backend = terrasim.get_backend("warp", device)
    rig = terrasim.run_wheel_rig(backend, soil, wheel, LOAD, slips, 0.01 if small else 0.005,
                                 distance=0.12 if small else 0.3)
    steady = rig.steady.set_index("slip")
    curve_slips = np.linspace(0.0, 0.4, 21)
    analytic = terrasim.solve_wheel(soil, wheel, np.full(curve_slips.size, LOAD), curve_slips)
    return {
        "particles": (slips, np.array(particles).T),
        "grid": (slips, np.array([steady.loc[slips, name].to_numpy() for name in
                                  ("sinkage_mean", "effective_force_mean", "torque_mean")])),
        "analytic": (curve_slips, np.array([analytic.sinkage, analytic.effective_force, analytic.torque])),
    }


def _figure(path: Path, results: dict) -> Path:
    from terrasim import io
    from terrasim.plots.style import new_figure

    fig, axes = new_figure(1, 3, size=(12.0, 3.6))
    quantities = (("sinkage [mm]", 1e3), ("drawbar pull [N]", 1.0), ("torque [N m]", 1.0))
    styles = {"particles": dict(marker="o", ls="none", color="C3", label="MPM particles"),
              "grid": dict(marker="s", ls="none", color="C0", label="grid rig (Muro's law)"),
              "analytic": dict(ls="-", color="0.4", label="analytic (Muro)")}
    for k, (ax, (label, scale)) in enumerate(zip(axes, quantities)):
        for name, (slips, values) in results.items():
            ax.plot(slips, scale * values[k], **styles[name])
        ax.set_xlabel("slip [-]")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"the paper's wheel at {LOAD:g} N: front soil's friction, c {COHESION / 1e3:g} kPa "
                 "(uncalibrated pair)", fontsize=10)
    return io.save_figure(path, fig, dpi=120)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("particles-vs-grid"))
    parser.add_argument("--small", action="store_true", help="one slip in a coarse bin (the test suite's size)")
    parser.add_argument("--device", default="cpu", help="cpu or cuda:N")
    options = parser.parse_args()
    print(main(options.out, options.small, options.device))
