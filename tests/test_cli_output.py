"""What the commands print, as a user in a pipe or a log file sees it: results on stdout, progress on stderr (a plain
line every few seconds when stderr is not a terminal), no library banners, and a quiet end when stdout closes early.
Each runs ``python -m terrasim`` in a child process with its output piped, as a shell pipe would."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

BANNERS = ("Warp CUDA warning", "Warp 1.", "[Taichi]")


def terrasim(*arguments, env: dict | None = None, timeout: float = 300.0) -> subprocess.CompletedProcess:
    """The CLI in a child process, stdout and stderr piped; the environment without our and Taichi's switches."""
    environment = {k: v for k, v in os.environ.items() if k not in ("TERRASIM_DEBUG", "ENABLE_TAICHI_HEADER_PRINT")}
    environment.update(env or {})
    return subprocess.run([sys.executable, "-m", "terrasim", *arguments], capture_output=True, text=True,
                          env=environment, timeout=timeout)


@pytest.mark.parametrize("backend", ["warp", "taichi"])
def test_a_grid_command_prints_no_library_banner(tmp_path, backend):
    """Warp's CUDA-driver warning (on a machine without the driver) and Taichi's banners are not the user's output."""
    done = terrasim("wheel", "--model", "grid", "--slip", "0.1", "--skid", "-0.1", "--backend", backend,
                    "--out", str(tmp_path / "w"))
    assert done.returncode == 0, done.stderr
    assert "wrote" in done.stdout
    printed = done.stdout + done.stderr
    assert not any(banner in printed for banner in BANNERS), printed


def test_terrasim_debug_lets_the_library_banners_through(tmp_path):
    """TERRASIM_DEBUG=1 is the switch: Taichi's import banner (printed on every machine) then appears."""
    done = terrasim("wheel", "--model", "grid", "--slip", "0.1", "--skid", "-0.1", "--backend", "taichi",
                    "--out", str(tmp_path / "w"), env={"TERRASIM_DEBUG": "1"})
    assert done.returncode == 0, done.stderr
    assert "[Taichi] version" in done.stdout + done.stderr


def test_a_library_start_that_fails_still_says_what_it_printed(capfd):
    """Its native and Python output is dropped when the start succeeds, written out when it raises."""
    from terrasim.kernels.start_up_output import quiet_start

    with quiet_start():
        os.write(2, b"native notice\n")
        print("python banner")
    assert capfd.readouterr() == ("", "")
    with pytest.raises(RuntimeError), quiet_start():
        os.write(2, b"driver error 36\n")
        print("[lib] starting")
        raise RuntimeError("no device")
    printed = capfd.readouterr()
    assert "driver error 36" in printed.err and "[lib] starting" in printed.err


@pytest.mark.parametrize("arguments", [["doctor", "--json", "--backend", "numpy"], ["run", "muro1997-4wd", "--check"]])
def test_a_closed_stdout_ends_the_command_quietly(arguments):
    """`terrasim doctor --json | head` printed "failed: [Errno 32] Broken pipe": the reader's going away is no
    failure of ours. The command ends with SIGPIPE's conventional status (128 + 13) and says nothing."""
    environment = {k: v for k, v in os.environ.items() if k != "TERRASIM_DEBUG"}
    process = subprocess.Popen([sys.executable, "-m", "terrasim", *arguments], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, env=environment)
    process.stdout.close()  # the reader is gone before the first line: every write to stdout meets EPIPE
    error = process.stderr.read().decode()
    assert process.wait(timeout=300) == 141, error
    assert error == ""


# "LABEL: 120/300 steps (40 %), " then "2.1 steps/s, 1 min 25 s left", "2.1 steps/s, done in 2 min 23 s", or, before
# the count first moves, "12 s so far" (and "LABEL: 0 steps, 0.2 s so far" while the total is not known yet)
TIME = r"(?:\d+ min )?[\d.]+ s"
LINE = (rf"(?P<label>[\w-]+): \d+(?:/\d+)? (?P<units>\w+)(?: \(\d+ %\))?, "
        rf"(?:[\d.e+]+ (?P=units)/s, )?(?:{TIME} left|done in {TIME}|{TIME} so far)")


def test_progress_lines_where_stderr_is_not_a_terminal():
    """A line every every_s while the count moves or not, the rate and time left in it, and a last one: done."""
    import io
    import re
    import time

    from terrasim.progress import Progress

    stream = io.StringIO()  # not a terminal
    with Progress("rwd-soft-patch", total=10, units="steps", stream=stream, every_s=0.05) as progress:
        for step in range(10):
            time.sleep(0.02)
            progress.update(step + 1)
        time.sleep(0.15)  # the count stands: the line still comes
    lines = stream.getvalue().splitlines()
    assert len(lines) >= 3, lines
    assert all(re.fullmatch(LINE, line) for line in lines) and any(" left" in line for line in lines), lines
    assert re.fullmatch(LINE, lines[-1]) and lines[-1].startswith("rwd-soft-patch: 10/10 steps (100 %), ")
    assert " done in " in lines[-1] and lines[-2].startswith("rwd-soft-patch: 10/10 steps")  # while it stood
    quiet = io.StringIO()
    with Progress("x", total=3, stream=quiet, every_s=0.0, show=False) as progress:
        progress.update(3)
    assert quiet.getvalue() == ""


def test_a_piped_run_prints_progress_lines_on_stderr_and_only_results_on_stdout(tmp_path):
    """`terrasim run ... 2>log`: plain lines in the log every --progress-every seconds (0.2 here; 5 s by default),
    none with --quiet; stdout holds the results alone."""
    import re

    arguments = ("run", "muro1997-4wd", "--set", "run.distance=0.15", "--progress-every", "0.2")
    done = terrasim(*arguments, "--out", str(tmp_path / "run"))
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.startswith("muro1997-4wd: ")]
    assert len(lines) >= 2 and all(re.fullmatch(LINE, line) for line in lines), done.stderr
    assert lines[-1].startswith("muro1997-4wd: 31/31 steps (100 %)") and " done in " in lines[-1]
    assert done.stdout.startswith("wrote ") and "steps/s" not in done.stdout
    quiet = terrasim(*arguments, "--out", str(tmp_path / "quiet"), "--quiet")
    assert quiet.returncode == 0 and "steps/s" not in quiet.stderr + quiet.stdout


def test_a_piped_sweep_prints_its_chunks_as_progress_lines_on_stderr(tmp_path, capsys):
    import re

    from terrasim.cli import main

    assert main(["sweep", "sweep-coarse", "--out", str(tmp_path / "sweep"), "--progress-every", "0.01",
                 "--chunk-size", "1", "--set", "sweep.models=['analytic']", "--set", "sweep.axes.layout=['4WD']"]) == 0
    printed = capsys.readouterr()
    lines = [line for line in printed.err.splitlines() if line.startswith("sweep: ")]
    assert len(lines) >= 2 and all(re.fullmatch(LINE, line) for line in lines), printed.err
    assert " done in " in lines[-1] and printed.out.startswith("wrote ") and "scenarios/s" not in printed.out
