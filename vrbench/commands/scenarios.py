"""``vrbench scenarios``, ``vrbench schema`` and ``vrbench validate``: scenario and sweep files.

A TOML file with a top-level ``scenarios`` key is a sweep (:mod:`vrbench.sweep`); any other is a
scenario (:mod:`vrbench.scenario`). Validation goes beyond the schema where it can without
loading data: dataset ids and params are checked against the dataset registry, renderer names
and parameter grids against the renderer plugins, and ``data.file`` paths for existence. A
sweep's (renderer, scenario) pairs beyond the renderer's declared capabilities are listed as
``unsupported`` (the run records them so, it does not fail them): they are not problems.
"""

from __future__ import annotations

import difflib
import functools
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from vrbench.scenario import (
    Scenario,
    ScenarioError,
    format_validation_error,
    load_scenario,
    read_toml,
)


@dataclass
class FileCheck:
    """The outcome of checking one file: problems make it invalid, notes are informational."""

    path: Path
    kind: str = "unknown"  # "scenario", "sweep" or "unknown" (unreadable)
    name: str | None = None
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: (renderer, scenario) pairs of a sweep the renderer cannot render, with the reasons.
    unsupported: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Whether the file has no problems."""
        return not self.problems


def is_sweep(raw: dict[str, Any]) -> bool:
    """Whether a parsed TOML mapping is a sweep (it has a ``scenarios`` key)."""
    return "scenarios" in raw


class _Registries:
    """Dataset and renderer registries, built on first use (validating imports no plugin)."""

    def __init__(self, data_dir=None):
        self.data_dir = data_dir
        self.notes: list[str] = []

    @functools.cached_property
    def datasets(self):
        from vrbench.datasets import default_dataset_registry

        return default_dataset_registry()

    @functools.cached_property
    def renderers(self):
        from vrbench.plugins import RendererRegistry

        return RendererRegistry()


_INTEGER_RANGES = {"uint8": (0, 255), "uint16": (0, 65535), "int16": (-32768, 32767),
                   "uint32": (0, 2**32 - 1), "int32": (-(2**31), 2**31 - 1)}


def _check_against_dataset(raw: dict[str, Any], spec: Any, check: FileCheck) -> None:
    """Rules that need the dataset's spec: analytic gradients, the default TF domain."""
    rec = raw.get("reconstruction")
    if (isinstance(rec, dict) and rec.get("gradient") == "analytic"
            and getattr(spec, "kind", None) != "procedural"):
        check.problems.append(f"reconstruction.gradient: 'analytic' needs a procedural dataset "
                              f"with a known field; {spec.name!r} is a {spec.kind} dataset (use "
                              "'central_difference')")
    tf = raw.get("classification")
    limits = _INTEGER_RANGES.get(getattr(spec, "dtype", None) or "")
    if not isinstance(tf, dict) or tf.get("domain") is not None or limits is None:
        return
    lo, hi = limits
    for key in ("opacity", "color"):
        points = tf.get(key)
        if not isinstance(points, list):
            continue
        for i, point in enumerate(points):
            v = point[0] if isinstance(point, list | tuple) and point else None
            if isinstance(v, int | float) and not lo <= v <= hi:
                check.problems.append(
                    f"classification.{key}: control point {i} at value {v} lies outside "
                    f"{spec.dtype} range [{lo}, {hi}] of dataset {spec.name!r}, the default "
                    "domain (move it inside, or set classification.domain)")
                break


def _check_dataset(raw: dict[str, Any], check: FileCheck, regs: _Registries) -> None:
    """Check the (raw) scenario's data file path, or its dataset id, params and TF range."""
    data = raw.get("data")
    if not isinstance(data, dict):
        return
    file, dataset = data.get("file"), data.get("dataset")
    if isinstance(file, str) and dataset is None:
        if not Path(file).is_file():
            check.problems.append(f"data.file: no such file {file} (paths are relative to the "
                                  "scenario file)")
        return
    if not isinstance(dataset, str):
        return
    reg = regs.datasets
    try:
        spec = reg.get(dataset)
    except Exception as exc:  # UnknownDatasetError: the message has a did-you-mean
        check.problems.append(f"data.dataset: {exc}")
        return
    params = data.get("params") or {}
    if isinstance(params, dict):
        try:
            reg.validate_params(dataset, params)
        except Exception as exc:  # DatasetParamsError: the message lists the accepted params
            check.problems.append(f"data.params: {exc}")
    _check_against_dataset(raw, spec, check)
    if getattr(spec, "kind", None) == "file":
        try:
            present = reg.locate(dataset, regs.data_dir) is not None
        except Exception:  # locating is advisory only
            present = True
        if not present:
            check.notes.append(f"dataset {dataset!r} is not in the data directory yet "
                               f"(`vrbench datasets fetch {dataset}` or --data-dir)")


def check_scenario_file(path: Path, regs: _Registries | None = None) -> FileCheck:
    """Validate one scenario file: schema, then dataset id, params and file paths.

    The dataset is checked even when the schema fails, so one run reports both.
    """
    regs = regs or _Registries()
    check = FileCheck(Path(path), kind="scenario")
    try:
        scenario = load_scenario(path)
    except ScenarioError as exc:
        check.problems.append(str(exc))
        try:
            raw = read_toml(path)
        except ScenarioError:
            return check
        _check_dataset(raw, check, regs)
        return check
    check.name = scenario.name
    _check_dataset(scenario.model_dump(), check, regs)
    return check


def _check_renderer(where: str, name: str, grid: list[dict], check: FileCheck,
                    regs: _Registries) -> None:
    reg = regs.renderers
    if name not in reg:
        known = ", ".join(reg.names()) or "none installed"
        close = difflib.get_close_matches(name, reg.names(), n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        check.problems.append(f"{where}.name: no renderer plugin named {name!r}; {hint}"
                              f"installed: {known} (see `vrbench plugins`)")
        return
    try:
        cls = reg.get(name)
    except Exception as exc:  # a broken or unavailable plugin: the file itself may be fine
        check.notes.append(f"{where}: params of {name!r} not checked: {exc}")
        return
    seen: set[str] = set()
    for combo in grid:
        try:
            cls.make_params(combo)
        except ValidationError as exc:
            lines = format_validation_error("", exc, cls.Params).splitlines()[1:]
            for line in lines:
                text = f"{where}.params.{line.strip()} ({name!r} with {combo})"
                key = line.strip()
                if key not in seen:
                    seen.add(key)
                    check.problems.append(text)
        except Exception as exc:
            check.problems.append(f"{where}.params: {name!r} rejects {combo}: {exc}")


def check_sweep_file(path: Path, regs: _Registries | None = None) -> FileCheck:
    """Validate a sweep file, every scenario it names, and its renderers and their params."""
    from vrbench.sweep import load_sweep

    regs = regs or _Registries()
    check = FileCheck(Path(path), kind="sweep")
    try:
        sweep = load_sweep(path)
    except ScenarioError as exc:
        check.problems.append(str(exc))
        return check
    check.name = sweep.name
    for i, scenario_path in enumerate(sweep.scenario_paths()):
        sub = check_scenario_file(scenario_path, regs)
        for p in sub.problems:
            check.problems.append(f"scenarios[{i}] ({sweep.scenarios[i]}): {p}")
        check.notes.extend(f"scenarios[{i}] ({sweep.scenarios[i]}): {n}" for n in sub.notes)
    _check_renderer("reference", sweep.reference.renderer, [dict(sweep.reference.params)],
                    check, regs)
    for i, r in enumerate(sweep.renderers):
        _check_renderer(f"renderers[{i}]", r.name, r.param_grid(), check, regs)
    _list_unsupported(sweep, check, regs)
    return check


def _list_unsupported(sweep, check: FileCheck, regs: _Registries) -> None:
    """Record each (renderer, scenario) pair of the sweep beyond the renderer's capabilities,
    the reference's included (its cases would get no reference image)."""
    from vrbench.planning import renderer_unsupported

    scenarios = []
    for i, path in enumerate(sweep.scenario_paths()):
        try:
            scenarios.append((sweep.scenarios[i], load_scenario(path)))
        except ScenarioError:  # reported as a problem already
            pass
    entries = [("reference", sweep.reference.renderer)] + [
        (f"renderers[{i}]", r.name) for i, r in enumerate(sweep.renderers)]
    for where, name in dict.fromkeys(entries):
        try:
            cls = regs.renderers.get(name)
        except Exception:  # unknown or broken: reported above
            continue
        for file, scenario in scenarios:
            reasons = renderer_unsupported(cls, scenario)
            if reasons:
                check.unsupported.append(f"{where} {name!r} x {file}: " + "; ".join(reasons))


def check_file(path: str | Path, regs: _Registries | None = None) -> FileCheck:
    """Validate a scenario or a sweep file (told apart by a top-level ``scenarios`` key)."""
    path = Path(path)
    try:
        raw = read_toml(path)
    except ScenarioError as exc:
        return FileCheck(path, problems=[str(exc)])
    if is_sweep(raw):
        return check_sweep_file(path, regs)
    return check_scenario_file(path, regs)


# -- vrbench validate ---------------------------------------------------------------------------
def validate_main(args) -> int:
    """Validate every file given; print each file's problems; exit 1 if any has one."""
    regs = _Registries(getattr(args, "data_dir", None))
    checks = [check_file(f, regs) for f in args.files]
    for c in checks:
        label = f"{c.kind} {c.name!r}" if c.name else c.kind
        if c.ok:
            print(f"OK    {c.path} ({label})")
        else:
            print(f"FAIL  {c.path} ({label})")
            for p in c.problems:
                print("      " + p.replace("\n", "\n      "))
        for n in c.notes:
            print(f"      note: {n}")
        for u in c.unsupported:
            print(f"      unsupported: {u}")
    for n in dict.fromkeys(regs.notes):
        print(f"note: {n}")
    bad = sum(not c.ok for c in checks)
    print(f"{len(checks)} file(s) checked, {bad} with problems")
    return 1 if bad else 0


# -- vrbench schema -----------------------------------------------------------------------------
def schema_main(args) -> int:
    """Print the JSON Schema of scenario files (of sweep files with ``--sweep``)."""
    if getattr(args, "sweep", False):
        from vrbench.sweep import Sweep

        schema = Sweep.model_json_schema()
    else:
        schema = Scenario.model_json_schema()
    print(json.dumps(schema, indent=2, ensure_ascii=False))
    return 0


# -- vrbench scenarios --------------------------------------------------------------------------
def _default_root() -> Path:
    import vrbench

    return Path(vrbench.__file__).resolve().parents[1] / "scenarios"


def collect(root: Path) -> dict[str, list[dict[str, Any]]]:
    """Scenarios, sweeps and unreadable files under ``root``, for listing."""
    out: dict[str, list[dict[str, Any]]] = {"scenarios": [], "sweeps": [], "errors": []}
    for path in sorted(root.rglob("*.toml")):
        rel = str(path.relative_to(root))
        try:
            raw = read_toml(path)
            if is_sweep(raw):
                from vrbench.sweep import load_sweep

                sw = load_sweep(path)
                out["sweeps"].append({"name": sw.name, "file": rel,
                                      "scenarios": len(sw.scenarios), "views": len(sw.views),
                                      "renderers": [r.name for r in sw.renderers],
                                      "description": sw.description})
                continue
            s = load_scenario(path)
        except ScenarioError as exc:
            out["errors"].append({"file": rel, "error": str(exc)})
            continue
        source = s.data.dataset if s.data.dataset is not None else Path(s.data.file).name
        out["scenarios"].append({"name": s.name, "file": rel, "dataset": source,
                                 "mode": "shaded" if s.shaded else "unshaded",
                                 "description": s.description})
    return out


def _table(rows: list[dict[str, Any]], columns: list[str]) -> list[str]:
    widths = {c: max([len(c)] + [len(str(r[c])) for r in rows]) for c in columns}
    lines = ["  ".join(c.upper().ljust(widths[c]) for c in columns).rstrip()]
    for r in rows:
        lines.append("  ".join(str(r[c]).ljust(widths[c]) for c in columns).rstrip())
    return lines


def list_main(args) -> int:
    """List the scenario (and sweep) files under ``--root``; exit 1 if some do not validate."""
    root = Path(args.root)
    if not root.is_dir() and args.root == "scenarios" and _default_root().is_dir():
        root = _default_root()
    if not root.is_dir():
        print(f"vrbench scenarios: no folder {root} (give --root FOLDER)", file=sys.stderr)
        return 2
    found = collect(root)
    if args.json:
        print(json.dumps({"root": str(root), **found}, indent=2))
    else:
        print(f"Scenarios in {root}:")
        if found["scenarios"]:
            print("\n".join(_table(found["scenarios"],
                                   ["name", "file", "dataset", "mode", "description"])))
        else:
            print("  (none)")
        if found["sweeps"]:
            print(f"\nSweeps in {root}:")
            rows = [{**s, "renderers": ",".join(s["renderers"])} for s in found["sweeps"]]
            print("\n".join(_table(rows, ["name", "file", "scenarios", "views", "renderers"])))
        for e in found["errors"]:
            print(f"\ninvalid: {e['error']}", file=sys.stderr)
    return 1 if found["errors"] else 0
