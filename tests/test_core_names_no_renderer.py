"""The core names no renderer: nothing under vrbench/ imports a plugin or special-cases one by
name; baselines, peers and the reference tolerance come from sweeps and the registry."""

from __future__ import annotations

import ast
import re
from pathlib import Path

CORE = Path(__file__).resolve().parents[1] / "vrbench"
BUILTIN_NAMES = ("raycast", "reference", "vtk-fixedpoint", "volpack", "mip", "shearwarp", "splat",
                 "texslice")


def _code_strings_and_imports(path: Path):
    """Imported module names and string constants outside docstrings."""
    tree = ast.parse(path.read_text())
    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docstrings.add(id(body[0].value))
    imports, strings = [], []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imports += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            imports.append(node.module)
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and id(node) not in docstrings):
            strings.append(node.value)
    return imports, strings


def test_no_core_module_imports_a_plugin_or_names_a_builtin_renderer():
    offenders = []
    for path in sorted(CORE.rglob("*.py")):
        if "kernels" in path.relative_to(CORE).parts:
            continue  # numba building blocks: no renderer logic
        imports, strings = _code_strings_and_imports(path)
        offenders += [f"{path.name}: imports {m}" for m in imports
                      if m.split(".")[0] in ("vrbench_renderers", "vrbench_mip")]
        for s in strings:
            for name in BUILTIN_NAMES:
                if name == "reference":
                    continue  # a word of the domain (reference images), not only a renderer
                if re.fullmatch(re.escape(name), s):
                    offenders.append(f"{path.name}: string {s!r}")
    # "vtk" as a package whose version the manifest records is not a renderer name
    assert offenders == []
