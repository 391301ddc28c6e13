"""The reference cache key follows every line of code the reference renderer runs."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import vrbench_renderers

import vrbench
from vrbench.reference_cache import source_closure

VRBENCH_DIR = Path(vrbench.__file__).parent
PLUGIN_DIR = Path(vrbench_renderers.__file__).parent

#: Computes the reference's cache key for a fixed scene in a fresh interpreter, looks it up in
#: the cache given as argv[1] and stores a dummy image there on a miss; prints hit or miss.
LOOKUP = textwrap.dedent("""
    import sys
    import numpy as np
    from vrbench.reference_cache import ReferenceCache, reference_key, renderer_version
    from vrbench_renderers.reference import ReferenceRenderer
    key = reference_key(scenario={"name": "s"}, volume_id={"v": 1}, camera={"c": 1},
                        width=4, height=4, renderer="reference", params={},
                        renderer_version=renderer_version(ReferenceRenderer))
    cache = ReferenceCache(sys.argv[1])
    if cache.get(key) is None:
        cache.put(key, np.zeros((4, 4, 4), np.float32))
        print("miss")
    else:
        print("hit")
""")


def _lookup(copy: Path, cache: Path) -> str:
    # cwd is the copy: ``python -c`` puts the working directory first on sys.path
    out = subprocess.run([sys.executable, "-c", LOOKUP, str(cache)], cwd=copy, env={
        "PYTHONPATH": str(copy), "PATH": "/usr/bin:/bin", "HOME": str(copy)},
        capture_output=True, text=True, timeout=120, check=True)
    return out.stdout.strip()


@pytest.fixture
def source_copy(tmp_path):
    """A temporary copy of vrbench and of the built-in plugins, importable first."""
    copy = tmp_path / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc")
    shutil.copytree(VRBENCH_DIR, copy / "vrbench", ignore=ignore)
    shutil.copytree(PLUGIN_DIR, copy / "vrbench_renderers", ignore=ignore)
    return copy


def _edited_files() -> list[str]:
    """Code the reference runs, in the core and in the plugin, relative to the copy."""
    closure = source_closure("vrbench_renderers.reference")
    files = ["vrbench/classification.py", "vrbench_renderers/_reference_kernels.py"]
    files += sorted(f"vrbench/kernels/{p.name}" for n, p in closure.items()
                    if n.startswith("vrbench.kernels.") and p.name != "__init__.py")[:1]
    return files


@pytest.mark.parametrize("edited", _edited_files())
def test_editing_code_the_reference_runs_misses_the_cache(source_copy, tmp_path, edited):
    cache = tmp_path / "cache"
    assert _lookup(source_copy, cache) == "miss"
    assert _lookup(source_copy, cache) == "hit"
    path = source_copy / edited
    path.write_text(path.read_text() + "\nEDITED_FOR_THE_CACHE_TEST = 1\n")
    assert _lookup(source_copy, cache) == "miss"


def test_code_the_reference_never_loads_keeps_the_cache(source_copy, tmp_path):
    cache = tmp_path / "cache"
    assert _lookup(source_copy, cache) == "miss"
    for unrelated in ("vrbench/report.py", "vrbench_renderers/vtk_fixedpoint.py"):
        path = source_copy / unrelated
        path.write_text(path.read_text() + "\nEDITED_FOR_THE_CACHE_TEST = 1\n")
    assert _lookup(source_copy, cache) == "hit"


def test_the_vrbench_version_is_in_the_key(source_copy, tmp_path):
    cache = tmp_path / "cache"
    assert _lookup(source_copy, cache) == "miss"
    init = source_copy / "vrbench" / "__init__.py"
    init.write_text(init.read_text().replace(f'"{vrbench.__version__}"', '"999.0"'))
    assert _lookup(source_copy, cache) == "miss"


def test_closure_follows_lazy_imports_and_parents():
    closure = source_closure("vrbench_renderers.reference")
    # the kernels are imported inside prepare(), the core modules at the top
    assert "vrbench_renderers._reference_kernels" in closure
    assert {"vrbench", "vrbench.camera", "vrbench.classification"} <= set(closure)
    assert "vrbench.report" not in closure
    assert all(p.is_file() for p in closure.values())
