"""The ``terrasim`` command.

Usage: terrasim <command> [options]; ``terrasim <command> --help`` for each. Exit codes: 0 success, 2 invalid input
(the message on stderr names the field, the value and what is accepted), 1 a failure during the run, 141 the reader
of the output went away (a pipe closed early, as in ``| head``).
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

from terrasim import __version__
from terrasim.errors import EXIT_FAILURE, EXIT_INVALID_INPUT, EXIT_OK, InputError, TerrasimError

# command -> module under terrasim.cli; each module has ``add_arguments(parser)`` and ``run(args) -> int``.
COMMANDS = {
    "run": ("run", "run a scene: a vehicle traverse on the soil grid, tables and ruts out"),
    "sweep": ("sweep", "a sweep of a scene: batched scenarios, resumable results, local or Ray"),
    "render": ("render", "render a saved run: rut images, profiles, videos, meshes (off-screen)"),
    "report": ("report", "one self-contained HTML page of a run or sweep folder: plots, images, the rut video"),
    "paper": ("paper", "regenerate Muro (1997): Figs 7-18, study tables, report.md claim by claim"),
    "wheel": ("wheel", "one wheel: driving and braking curves, the towed wheel, stress distributions"),
    "optimise": ("optimise", "the best design by gradients: e (H, wheel width) for the largest T_Dmax on a slope"),
    "rig": ("rig", "a single-wheel test rig on the grid: constant speed and slip, steady sinkage, pull, torque"),
    "particle-rig": ("particle_rig", "the rig in a particle soil (MLS-MPM sand): sinkage, pull, torque, a picture"),
    "identify": ("identify", "fit soil constants to measured wheel curves (least squares with gradients)"),
    "calibrate": ("calibrate", "a grid soil from the particle soil's virtual plate and compression tests"),
    "doctor": ("doctor", "check the install: versions, backends, devices and a short physics self-check"),
    "scene-keys": ("scene_keys", "every key a scene file takes (--set KEY=VALUE): type, unit, range, default, meaning"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own exit code 2 matches ours; keep its message
        self.print_usage(sys.stderr)
        self.exit(EXIT_INVALID_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="terrasim", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"terrasim {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (module_name, help_text) in COMMANDS.items():
        module = importlib.import_module(f"terrasim.cli.{module_name}")
        sub = commands.add_parser(name, help=help_text, description=module.__doc__)
        module.add_arguments(sub)
        sub.set_defaults(_run=module.run)
    return parser


def _join_negative_values(argv: list[str]) -> list[str]:
    """Let ``--skid -0.4:0:0.01`` mean ``--skid=-0.4:0:0.01``: argparse would read a leading '-' as an option."""
    joined, index = [], 0
    while index < len(argv):
        token = argv[index]
        following = argv[index + 1] if index + 1 < len(argv) else ""
        if token.startswith("--") and "=" not in token and len(following) > 1 and following[0] == "-" and (
            following[1].isdigit() or following[1] == "."
        ):
            joined.append(f"{token}={following}")
            index += 2
        else:
            joined.append(token)
            index += 1
    return joined


def _check_out(out) -> None:
    """Every command's --out is a folder: a file there is refused before any work (not after it, at the first write)."""
    from pathlib import Path

    if out is not None and Path(out).exists() and not Path(out).is_dir():
        raise InputError("--out", str(out), "a folder (new or existing); this path is a file")


def _configure_progress(every_s) -> None:
    """A command's --progress-every: the seconds between plain progress lines (where stderr is not a terminal)."""
    from terrasim import progress
    from terrasim.errors import check_range

    progress.configure(None if every_s is None else check_range("--progress-every", every_s, low=0.0, low_open=True))


def _library_start_up_output() -> None:
    """Warp's driver warning and Taichi's banners only with TERRASIM_DEBUG set: the CLI reads the environment and
    tells the kernels (``start_up_output``), which never read it."""
    from terrasim import show_start_up_output

    debug = bool(os.environ.get("TERRASIM_DEBUG"))
    if not debug:  # Taichi's own switch for the banner it prints on import (child processes inherit it)
        os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
    show_start_up_output(debug)


def _output_closed() -> int:
    """The reader of our output went away (``terrasim doctor --json | head``): end quietly, with the status a Unix
    tool killed by SIGPIPE has (128 + 13 = 141: the output was cut short, so not 0; a shell pipeline reports the
    reader's status unless ``pipefail`` asks for ours), without dying by the signal (Python ignores it and raises
    BrokenPipeError instead). stdout and stderr then point at /dev/null, so that Python's own flush at exit has
    nowhere to fail, as Python's documentation on SIGPIPE (the signal module) advises."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    for stream in (sys.stdout, sys.stderr):
        try:
            os.dup2(devnull, stream.fileno())
        except (AttributeError, OSError, ValueError):  # a stream without a descriptor (captured): nothing to flush
            pass
    os.close(devnull)
    return 128 + signal.SIGPIPE


def main(argv: list[str] | None = None) -> int:
    argv = _join_negative_values(sys.argv[1:] if argv is None else list(argv))
    args = build_parser().parse_args(argv)
    _library_start_up_output()
    try:
        _check_out(getattr(args, "out", None))
        _configure_progress(getattr(args, "progress_every", None))
        code = int(args._run(args) or EXIT_OK)
        sys.stdout.flush()  # a reader gone shows here, not in Python's flush at exit
        return code
    except BrokenPipeError:  # before OSError: not a failure of the command
        return _output_closed()
    except InputError as error:
        print(f"terrasim {args.command}: invalid input: {error}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    except TerrasimError as error:
        print(f"terrasim {args.command}: failed: {error}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print(f"terrasim {args.command}: interrupted", file=sys.stderr)
        return EXIT_FAILURE
    except MemoryError:
        print(f"terrasim {args.command}: failed: out of memory; use a larger cell size, a smaller terrain or fewer "
              "points", file=sys.stderr)
        return EXIT_FAILURE
    except OSError as error:  # a file that cannot be written or read: the message names it
        print(f"terrasim {args.command}: failed: {error}", file=sys.stderr)
        return EXIT_FAILURE
    except Exception as error:  # noqa: BLE001 - a defect of ours: say so in one line, the traceback on request
        if os.environ.get("TERRASIM_DEBUG"):
            raise
        print(f"terrasim {args.command}: internal error: {type(error).__name__}: {error}\n"
              "  this is a terrasim bug; TERRASIM_DEBUG=1 shows the traceback to report with it", file=sys.stderr)
        return EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
