"""The backends a benchmark runs on: each name on each device this machine has, under a schedule given as
``--schedule field=value,...``."""

from __future__ import annotations


def backends(names, devices, schedule: str | None = None):
    """Each backend of ``names`` on each device of ``devices`` that this machine has, under its device's default
    schedule with the fields of ``schedule`` (``field=value,...``: ``schedules``) it has."""
    from terrasim.errors import BackendUnavailableError
    from terrasim.kernels.registry import get_backend

    for name in names:
        for device in devices:
            if name == "numpy" and device != "cpu":
                continue
            try:
                yield get_backend(name, device, schedules(schedule, [name], [device])[name, device])
            except BackendUnavailableError as error:
                print(f"skip {name} on {device}: {error}")


def schedules(text: str | None, names, devices) -> dict:
    """(backend name, device) -> its device's default schedule with the fields of ``text`` (``field=value,...``) that
    its schedule has. A field no backend's schedule has, or a value out of range, is an ``InputError`` naming it."""
    from terrasim.errors import InputError
    from terrasim.kernels.schedule import SCHEDULES, field_docs, parse_settings, schedule_with

    settings = parse_settings(text)
    kinds = [SCHEDULES[name] for name in dict.fromkeys(names)]
    for field in settings:
        if not any(field in field_docs(kind) for kind in kinds):
            raise InputError("--schedule", field, "a field of " + "; ".join(
                f"{kind.__name__}: {', '.join(field_docs(kind)) or '(none)'}" for kind in kinds))
    chosen = {}
    for name in names:
        for device in devices:
            chosen[name, device] = schedule_with(name, device, {field: value for field, value in settings.items()
                                                                if field in field_docs(SCHEDULES[name])})
            chosen[name, device].check_device(device)
    return chosen
