"""MkDocs hooks: the command reference (``cli.md``) from the CLI's own parsers, and the Python API reference
(``api.md``) from the public objects' signatures and docstrings, written at each build. (mkdocstrings' static
loader cannot follow the package's mapping of ``analytic/``, ``kernels/`` and ``vehicle/`` into ``terrasim``.)"""

import argparse

import inspect

PAGE = "cli.md"
API_PAGE = "api.md"
API_MARKER = "<!-- the reference, generated -->"


def on_page_read_source(page, config):
    if page.file.src_uri == API_PAGE:
        return _api_page(page)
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
