"""Ray for sweeps: connect (a local cluster of this machine's CPUs, or one at an address), and one task per chunk
with its resource needs declared: one GPU for a CUDA chunk (so a machine of N GPUs runs N at once, each on its own
device), else one CPU. Ray does the scheduling."""

from __future__ import annotations

import time

from terrasim.errors import InputError


def connect(address: str | None, num_cpus: int | None = None, num_gpus: int | None = None):
    """Ray at ``address``, or a local cluster of this machine (``num_cpus`` CPU workers, ``num_gpus`` GPUs: default
    all it has). A GPU task declares one GPU, so a local cluster of N GPUs runs N chunks at once. A sweep connects
    before it writes anything: Ray missing or a cluster that does not answer is an ``InputError``, the folder
    untouched."""
    try:
        import ray
    except ImportError:
        raise InputError("--executor", "ray", "local, or ray once Ray is installed (pip install 'terrasim[cluster]'; "
                         "it is not installed here)") from None
    if address:
        _check_answers(address)
    if ray.is_initialized():
        return ray
    try:
        if address:
            ray.init(address=address, ignore_reinit_error=True, logging_level="ERROR", log_to_driver=False)
        else:
            ray.init(num_cpus=num_cpus, num_gpus=num_gpus, ignore_reinit_error=True, logging_level="ERROR",
                     log_to_driver=False, include_dashboard=False)
    except Exception as error:  # noqa: BLE001 - Ray raises many types (connection, authentication, ...)
        raise InputError("--ray-address", address or "local", f"a Ray cluster that answers ({error})") from None
    return ray


def _check_answers(address: str, timeout: float = 3.0) -> None:
    """A TCP connect to host:port first, so a dead address is an error in seconds, before any work."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise InputError("--ray-address", address, "HOST:PORT of a running Ray cluster")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as error:
        raise InputError("--ray-address", address, f"a Ray cluster that answers ({error})") from None


def _task(arguments, chunk, device):
    from terrasim.sweep.evaluate import evaluate_chunk

    started = time.perf_counter()
    table = evaluate_chunk(*arguments, chunk, device)
    return table, time.perf_counter() - started


def submit(ray, chunks, arguments, device, task=None) -> dict:
    """{object reference: chunk} for every chunk, ``task(arguments, chunk, device)`` (default: a steady sweep's
    chunk). On CUDA each task asks for one GPU and runs on the one Ray gives it (Ray sets CUDA_VISIBLE_DEVICES, so
    it is cuda:0 inside the task)."""
    gpu = device.startswith("cuda")
    remote = ray.remote(num_gpus=1 if gpu else 0, num_cpus=0 if gpu else 1, max_retries=2)(task or _task)
    reference = ray.put(arguments)
    return {remote.remote(reference, chunk, "cuda:0" if gpu else device): chunk for chunk in chunks}


def as_completed(ray, futures: dict):
    """(chunk, its task's result) for each of ``futures`` ({object reference: chunk}), in the order they finish."""
    waiting = dict(futures)
    while waiting:
        ready, _ = ray.wait(list(waiting), num_returns=1)
        for reference in ready:
            yield waiting.pop(reference), ray.get(reference)


def traverse_task(arguments, chunk, device):
    """A traverse sweep's chunk as one batch on the task's device: its tables, final terrains and kept frames, and
    the seconds it took (no checkpoint inside: a chunk a cluster loses runs again)."""
    from terrasim.sweep.traverse import evaluate_chunk

    source, base_overrides, spec = arguments
    started = time.perf_counter()
    outputs = evaluate_chunk(source, base_overrides, chunk, spec, device)
    return outputs, time.perf_counter() - started
