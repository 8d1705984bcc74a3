"""The kernels' numba cache (envs/numba_cache.py): keyed by all kernel sources, so that an edit of
a callee's file cannot leave a caller's cached machine code stale."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from envs import numba_cache
from envs.coupling_kernels import linearised_substeps
from envs.tissue.kernels import contact_newton
from envs.tissue.step_kernel import solve_step

ENVS = Path(numba_cache.__file__).resolve().parent


def _envs_imports(path: Path) -> set[str]:
    """The envs modules a file imports, as paths relative to envs/."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("envs."):
            out.add(node.module[len("envs."):].replace(".", "/") + ".py")
    return out


def test_every_kernel_file_is_hashed_and_kernels_import_only_kernels():
    defining = {str(p.relative_to(ENVS)) for p in ENVS.rglob("*.py")
                if "@kernel" in p.read_text() and p.name != "numba_cache.py"}
    assert defining == set(numba_cache.KERNEL_SOURCES)
    hashed = set(numba_cache.KERNEL_SOURCES) | {"numba_cache.py"}
    for rel in numba_cache.KERNEL_SOURCES:
        # anything a kernel file imports from the package is compiled into its kernels
        # (functions, module constants): it must be hashed too
        assert _envs_imports(ENVS / rel) <= hashed, rel


@pytest.mark.parametrize("fn", [contact_newton, solve_step, linearised_substeps])
def test_kernels_cache_in_the_hashed_directory(fn):
    assert fn._cache._cache_path.startswith(numba_cache.CACHE_DIR)
    assert Path(numba_cache.CACHE_DIR).name.endswith(numba_cache._sources_digest())


def test_an_edit_of_any_kernel_source_changes_the_directory(tmp_path, monkeypatch):
    for rel in numba_cache.KERNEL_SOURCES:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_bytes((ENVS / rel).read_bytes())
    monkeypatch.setattr(numba_cache, "_ROOT", tmp_path)
    base = numba_cache._sources_digest()
    assert base == numba_cache._sources_digest()
    for rel in numba_cache.KERNEL_SOURCES:
        original = (tmp_path / rel).read_bytes()
        (tmp_path / rel).write_bytes(original + b"\n")
        assert numba_cache._sources_digest() != base, rel
        (tmp_path / rel).write_bytes(original)
