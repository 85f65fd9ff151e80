"""Conventions that keep one physics source: physics files import neither warp nor taichi, are written against
``ops`` only, and every backend module stays thin."""

from __future__ import annotations

import ast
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
