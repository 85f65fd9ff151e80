"""MkDocs hooks: the command reference (``cli.md``) from the CLI's own parsers, and the Python API reference
(``api.md``) from the public objects' signatures and docstrings, written at each build. (mkdocstrings' static
loader cannot follow the package's mapping of ``analytic/``, ``kernels/`` and ``vehicle/`` into ``terrasim``.)"""

import argparse

import inspect

PAGE = "cli.md"
API_PAGE = "api.md"
API_MARKER = "<!-- the reference, generated -->"
SOILS_PAGE = "soils.md"
SOILS_MARKER = "<!-- the shipped soils, generated -->"


def on_page_read_source(page, config):
    if page.file.src_uri == API_PAGE:
        return _api_page(page)
    if page.file.src_uri == SOILS_PAGE:
        return _soils_page(page)
    if page.file.src_uri != PAGE:
        return None
    from terrasim.cli import build_parser

    parser = build_parser()
    lines = ["# Commands", "", "Generated from `terrasim`'s parsers at each docs build: every command, its options and "
             "their defaults.", ""]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                lines += [f"## terrasim {name}", "", "```text", sub.format_help().rstrip(), "```", ""]
    return "\n".join(lines)


def _api_page(page) -> str:
    """The hand-written head of ``api.md`` and, for each section's names, the object's signature and docstring."""
    import terrasim

    head, _, sections = open(page.file.abs_src_path, encoding="utf-8").read().partition(API_MARKER)
    lines = [head.rstrip(), ""]
    for line in sections.splitlines():
        if line.startswith("## "):
            lines += [line, ""]
        elif line.strip().startswith("- "):
            name = line.strip()[2:].strip("` ")
            value = getattr(terrasim, name)
            try:
                signature = f"{name}{inspect.signature(value)}"
            except (TypeError, ValueError):
                signature = name
            kind = "class" if inspect.isclass(value) else "function"
            lines += [f"### `terrasim.{name}`", "", f"*{kind}*, from `{value.__module__}`", "", "```python",
                      signature, "```", "", "```text", inspect.cleandoc(value.__doc__ or ""), "```", ""]
    return "\n".join(lines)


def _soils_page(page) -> str:
    """The hand-written head of ``soils.md`` and, for each shipped soil, its names, description, source and
    constants as the code holds them (SI, after the file's units are converted)."""
    from terrasim.scene.library import soil_file, soil_names

    head = open(page.file.abs_src_path, encoding="utf-8").read().partition(SOILS_MARKER)[0]
    lines = [head.rstrip(), "", "## The shipped soils", "",
             "Generated from `scenes/soils/` at each docs build, the constants in SI as the code holds them.", ""]
    files = {}
    for name in soil_names():
        files.setdefault(id(soil_file(name)), soil_file(name))
    for spec in sorted(files.values(), key=lambda spec: spec.name):
        soil = spec.to_soil()
        aliases = f" (alias {', '.join(f'`{alias}`' for alias in spec.aliases)})" if spec.aliases else ""
        lines += [f"### `{spec.name}`{aliases}", "", f"{spec.description}. Source: {spec.source}. Law: {soil.law}; "
                  f"file units: {spec.units}.", "", "| constant | value (SI) |", "|---|---|"]
        if spec.law == "scm":  # under Chrono's names, as the file gives them
            constants = {name: value for name, value in vars(spec.scm).items() if isinstance(value, float)}
        else:
            constants = {field: getattr(soil, field) for field in _SOIL_FIELDS}
        lines += [f"| `{field}` | {value:.6g} |" for field, value in constants.items()]
        lines.append("")
    return "\n".join(lines)


_SOIL_FIELDS = ("k_c", "k_phi", "n", "k_c_unload", "k_phi_unload", "n_unload", "cohesion", "friction", "shear_rate",
                "slip_sinkage_coefficient", "slip_sinkage_pressure_exponent", "slip_sinkage_slippage_exponent")
