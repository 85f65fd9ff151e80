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
