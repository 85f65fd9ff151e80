"""Conventions that keep one physics source: physics files import neither warp nor taichi, are written against
``ops`` only, and every backend module stays thin."""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PHYSICS = sorted((ROOT / "kernels" / "physics").glob("*.py"))


def test_physics_files_import_no_dsl():
    for path in PHYSICS:
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            assert not any(n.split(".")[0] in ("warp", "taichi", "numpy") for n in names), (path.name, names)


def test_physics_functions_have_a_single_return():
    """Taichi rejects a return inside a runtime branch of an inlined function: one return, at the end."""
    for path in PHYSICS:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and any(isinstance(d, ast.Attribute) and d.attr == "func"
                                                         for d in node.decorator_list):
                returns = [n for n in ast.walk(node) if isinstance(n, ast.Return)]
                assert len(returns) == 1 and node.body[-1] is returns[0], (path.name, node.name)


def test_backend_shells_hold_no_physics():
    """Backend modules never name a soil constant or law: they index, launch and reduce."""
    physics_words = ("k_phi", "cohesion", "friction", "shear_rate", "recovery(", "slippage(")
    for path in (ROOT / "kernels" / "backends").glob("*_backend.py"):
        text = path.read_text()
        assert not any(word in text for word in physics_words), path.name


def test_warp_refuses_grids_its_flat_offsets_cannot_address():
    """Warp's cell kernels read the grids at flat offsets: a strided view would be read wrongly, so it is refused
    with a message that says why (a contiguous grid passes)."""
    import numpy as np
    import pytest
    import warp as wp

    from terrasim.kernels.backends import warp_backend

    grid = wp.array(np.zeros((2, 4, 6), dtype=np.float32), device="cpu")
    warp_backend._contiguous_grids([grid])
    with pytest.raises(ValueError, match="not contiguous"):
        warp_backend._contiguous_grids([grid[:, :, ::2]])


# Device-only bodies that may branch outside ``BRANCHES`` (NumPy never calls them: see their docstrings).
BRANCHING_BODIES = {"cell_contribution"}


def test_physics_branches_only_behind_ops_branches():
    """An ``if`` in the physics is ``if BRANCHES:`` (with its ``ops.where`` twin under ``else``) or sits inside one:
    NumPy evaluates every cell at once and takes the ``else`` side, the device shells the branch."""
    for path in PHYSICS:
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.FunctionDef) or node.name in BRANCHING_BODIES or not any(
                    isinstance(d, ast.Attribute) and d.attr == "func" for d in node.decorator_list):
                continue
            guarded = set()
            for branch in (n for n in ast.walk(node) if isinstance(n, ast.If)):
                if isinstance(branch.test, ast.Name) and branch.test.id == "BRANCHES":
                    assert branch.orelse, (path.name, node.name, "if BRANCHES: needs the ops.where path as else")
                    guarded.update(id(n) for stmt in branch.body for n in ast.walk(stmt))
            for branch in (n for n in ast.walk(node) if isinstance(n, ast.If)):
                is_guard = isinstance(branch.test, ast.Name) and branch.test.id == "BRANCHES"
                assert is_guard or id(branch) in guarded, (path.name, node.name, branch.lineno)


def test_warp_band_walk_visits_each_cell_once():
    """Warp's band walk (``cell_at`` of the band's code) orders a window's cells as the band of columns [lo, hi), then
    those before and after it: a permutation of the window's cells, also where the band is empty or touches an
    edge (then a part is empty and its division is never reached)."""
    import numpy as np
    import warp as wp

    from terrasim.kernels.backends import warp_device

    band_walk = warp_device.WALK_CODES["band"]

    @wp.kernel
    def walk(count_y: int, count_x: int, lo: int, hi: int, rows: wp.array(dtype=int), columns: wp.array(dtype=int)):
        k = wp.tid()
        jj, ii = warp_device.cell_at(k, count_y, count_x, band_walk, lo, hi)
        rows[k] = jj
        columns[k] = ii

    count_y, count_x = 5, 9
    for lo, hi in ((3, 7), (0, 4), (5, 9), (0, 9), (4, 4), (0, 0), (9, 9)):
        rows, columns = (wp.zeros(count_y * count_x, dtype=int, device="cpu") for _ in range(2))
        wp.launch(walk, dim=count_y * count_x, inputs=[count_y, count_x, lo, hi, rows, columns], device="cpu")
        cells = rows.numpy() * count_x + columns.numpy()
        assert sorted(cells) == list(range(count_y * count_x)), (lo, hi)
        band = (hi - lo) * count_y
        assert np.all((columns.numpy()[:band] >= lo) & (columns.numpy()[:band] < hi)), (lo, hi)


def test_warp_index_helpers_are_the_divisions_they_replace():
    """Warp's shells skip integer divisions where they can: a thread's next cell a block's width on
    (``_step_along_rows``, up to several rows' wraps a step) and a world's row of an array (``_world_row``: 0 for a
    shared array, w for one with a row a world, the modulo otherwise) give divmod's and the modulo's values."""
    import numpy as np
    import warp as wp

    from terrasim.kernels.backends import warp_device

    @wp.kernel
    def walk(start: int, step: int, count_x: int, rows: wp.array(dtype=int), columns: wp.array(dtype=int)):
        trip = wp.tid()
        jj, ii = warp_device._divide(start, count_x)
        for _ in range(trip):
            jj, ii = warp_device._step_along_rows(jj, ii, step, count_x)
        rows[trip] = jj
        columns[trip] = ii

    @wp.kernel
    def world_rows(counts: wp.array(dtype=int), rows: wp.array2d(dtype=int)):
        w, c = wp.tid()
        rows[w, c] = warp_device._world_row(w, counts[c])

    trips = 12
    for start, step, count_x in ((0, 1, 7), (5, 64, 103), (37, 128, 37), (3, 300, 7), (0, 64, 64)):
        rows, columns = (wp.zeros(trips, dtype=int, device="cpu") for _ in range(2))
        wp.launch(walk, dim=trips, inputs=[start, step, count_x, rows, columns], device="cpu")
        expected = np.divmod(start + step * np.arange(trips), count_x)
        assert np.array_equal(rows.numpy(), expected[0]) and np.array_equal(columns.numpy(), expected[1])
    counts = np.array([1, 3, 16, 40, 41, 1000])
    rows = wp.zeros((40, counts.size), dtype=int, device="cpu")
    wp.launch(world_rows, dim=rows.shape, inputs=[wp.array(counts, dtype=int, device="cpu"), rows], device="cpu")
    assert np.array_equal(rows.numpy(), np.arange(40)[:, None] % counts[None, :])


# --- kernel arguments: grouped, suffixed ----------------------------------------------------------------------------
# Every Warp and Taichi kernel lists its parameters under group comments, in this order (a group may be absent): the
# terrain's fixed data, what the soil remembers (read), results of an earlier launch (read), what the launch is told,
# what the soil remembers (written), other results (written). Reads end in ``_in``, writes in ``_out``.
GROUPS = ("Model", "State in", "In", "Control", "State out", "Out")
SUFFIXES = {"State in": "_in", "In": "_in", "State out": "_out", "Out": "_out"}
GROUP_COMMENT = re.compile(r"#\s*(State in|State out|Model|Control|In|Out)\b")


def _is_kernel(decorator) -> bool:
    """``@wp.kernel(...)``, ``@wp.kernel`` or ``@ti.kernel``."""
    target = decorator.func if isinstance(decorator, ast.Call) else decorator
    return isinstance(target, ast.Attribute) and target.attr == "kernel" and isinstance(target.value, ast.Name) \
        and target.value.id in ("wp", "ti")


def _argument_problems(source: str) -> tuple[list[str], list[str]]:
    """(the kernels of ``source``, what breaks the convention in them)."""
    comments = {token.start[0]: token.string for token in tokenize.generate_tokens(io.StringIO(source).readline)
                if token.type == tokenize.COMMENT}
    kernels, problems = [], []
    for node in ast.walk(ast.parse(source)):
        if not (isinstance(node, ast.FunctionDef) and any(_is_kernel(d) for d in node.decorator_list)):
            continue
        kernels.append(node.name)
        group, order, line = None, -1, node.lineno
        for argument in node.args.args:
            for number in range(line, argument.lineno):  # the group comments above this parameter
                match = GROUP_COMMENT.match(comments.get(number, ""))
                if match:
                    group = match.group(1)
                    if GROUPS.index(group) <= order:
                        problems.append(f"{node.name}: group {group!r} out of order")
                    order = GROUPS.index(group)
            line = argument.lineno
            name = argument.arg
            if group is None:
                problems.append(f"{node.name}: {name} under no group comment")
            elif group in SUFFIXES and not name.endswith(SUFFIXES[group]):
                problems.append(f"{node.name}: {name} under # {group} does not end in {SUFFIXES[group]}")
            elif group not in SUFFIXES and name.endswith(("_in", "_out")):
                problems.append(f"{node.name}: {name} under # {group} ends in _in or _out")
    return kernels, problems


def test_every_kernel_groups_its_arguments_with_in_and_out_suffixes():
    """Every Warp and Taichi kernel of the product (``kernels/``): parameters under ``# Model``, ``# State in``,
    ``# In``, ``# Control``, ``# State out``, ``# Out``, in that order, reads ending in ``_in``, writes in ``_out``."""
    found = {}
    for path in sorted((ROOT / "kernels").rglob("*.py")):
        kernels, problems = _argument_problems(path.read_text())
        assert problems == [], path.name
        found.update({(path.name, name): True for name in kernels})
    warp = {"contact_kernel", "rut_kernel", "fused_kernel", "boxed_kernel", "finish_kernel", "section_kernel",
            "tie_kernel", "gradient_kernel"}
    taichi = {"contact_kernel", "rut_kernel", "fused_kernel", "solve_kernel"}
    assert {name for file, name in found if file == "warp_kernels.py"} == warp
    assert {name for file, name in found if file == "taichi_kernels.py"} == taichi


def test_the_argument_check_refuses_what_breaks_the_convention():
    """The check above fails a kernel without group comments, one whose groups are out of order, a state input
    without ``_in``, an output without ``_out`` and a control argument that claims a suffix."""
    def problems(signature: str) -> list[str]:
        return _argument_problems(f"@wp.kernel\ndef k(\n{signature}\n):\n    pass\n")[1]

    grouped = "    # Model\n    cell_size: float,\n    # State in\n    height_in: F3,\n    # Out\n    sums_out: F2,"
    assert problems(grouped) == []
    assert problems("    cell_size: float, height: F3,") == ["k: cell_size under no group comment",
                                                               "k: height under no group comment"]
    assert problems("    # Control\n    wheel: F2,\n    # Model\n    cell_size: float,") == [
        "k: group 'Model' out of order"]
    assert problems("    # State in\n    height: F3,") == ["k: height under # State in does not end in _in"]
    assert problems("    # Out\n    sums: F2,") == ["k: sums under # Out does not end in _out"]
    assert problems("    # Control\n    wheel_in: F2,") == ["k: wheel_in under # Control ends in _in or _out"]
    assert _argument_problems("@ti.kernel\ndef k(a: F1):\n    pass\n")[1] == ["k: a under no group comment"]
