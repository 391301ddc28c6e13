"""``vrbench render SCENARIO --renderer R -o FILE``: render one image and print its timings."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any


class ParamError(ValueError):
    """A ``--param`` that is malformed or that the renderer does not accept."""


def parse_params(items: list[str], params_model) -> dict[str, Any]:
    """Turn ``["k=v", ...]`` into values of the renderer's ``Params`` field types.

    Each value is validated against its field's type (so ``step=0.5`` becomes a float,
    ``jitter=true`` a bool); a value the field's type rejects as text is tried as JSON
    (``[1, 2]``, ``null``).

    Raises
    ------
    ParamError
        Not of the form ``KEY=VALUE``, an unknown key (the message lists the known ones), or a
        value of the wrong type.
    """
    from pydantic import TypeAdapter, ValidationError

    fields = params_model.model_fields
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParamError(f"--param {item!r} is not of the form KEY=VALUE (e.g. step=0.5)")
        if key not in fields:
            known = ", ".join(fields) or "(none)"
            raise ParamError(f"--param {key}: unknown parameter; this renderer takes {known} "
                             "(see `vrbench plugins`)")
        adapter = TypeAdapter(fields[key].annotation)
        try:
            out[key] = adapter.validate_python(raw.strip())
            continue
        except ValidationError as exc:
            first = exc
        try:
            out[key] = adapter.validate_python(json.loads(raw))
        except (ValueError, ValidationError):
            msg = first.errors()[0]["msg"]
            raise ParamError(f"--param {key}={raw}: {msg}") from None
    return out


def main(args) -> int:
    """Render one view of a scenario with one renderer and write an EXR or PNG."""
    from rich.console import Console
    from rich.table import Table

    from vrbench.config import data_dir
    from vrbench.plugins import PluginError, default_renderer_registry
    from vrbench.runner import error_text, make_camera, render_timed
    from vrbench.scenario import ScenarioError, load_scenario
    from vrbench.views import resolve_view

    out_path = Path(args.output)
    suffix = out_path.suffix.lower()
    if suffix not in (".exr", ".png"):
        print(f"vrbench render: --output {out_path} must end in .exr or .png", file=sys.stderr)
        return 2
    if args.size < 1 or not args.magnification > 0:
        print("vrbench render: --size must be >= 1 and --magnification > 0", file=sys.stderr)
        return 2
    try:
        cls = default_renderer_registry().get(args.renderer)
        reason = cls.unavailable_reason()
        if reason is not None:
            raise PluginError(f"renderer {args.renderer!r} is unavailable here: {reason}")
        params = cls.make_params(parse_params(args.param, cls.Params))
        scenario = load_scenario(args.scenario)
        view_name, direction = resolve_view(args.view)
    except (PluginError, ScenarioError, ParamError) as exc:
        print(f"vrbench render: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:  # a params model or view resolver rejection
        print(f"vrbench render: {error_text(exc)}", file=sys.stderr)
        return 2

    from vrbench.datasets import load_volume
    from vrbench.imageio import write_exr, write_png

    try:
        volume = load_volume(scenario.data, data_dir=data_dir(args.data_dir))
    except Exception as exc:
        print(f"vrbench render: cannot load the volume of {args.scenario}: {error_text(exc)}",
              file=sys.stderr)
        return 2
    size = int(args.size)
    camera = make_camera(scenario, volume, direction, args.magnification)
    renderer = cls()
    t0 = time.perf_counter()
    prepared = renderer.prepare(volume, scenario, params)
    prepare_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    renderer.render(prepared, camera, size, size)  # warm-up: compiles land here
    compile_s = time.perf_counter() - t0
    frames = render_timed(renderer, prepared, camera, size, size, 1, args.renderer)
    params_dict = params.model_dump(mode="json")

    out_path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".exr":
        write_exr(out_path, frames.image, {
            "scenario": scenario.name, "scenario_file": str(args.scenario),
            "renderer": args.renderer, "params": params_dict, "view": view_name,
            "view_direction": list(direction), "magnification": float(args.magnification),
            "width": size, "height": size, "camera": camera.describe(),
            "view_matrix": camera.view_matrix().ravel().tolist(), "prepare_s": prepare_s,
            "compile_s": compile_s, "time_median_s": frames.median, "counters": frames.counters})
    else:
        write_png(out_path, frames.image, scenario.background)

    console = Console()
    t = Table(title=f"{args.renderer} on {scenario.name}, view {view_name}, "
              f"{size}x{size}, magnification {args.magnification:g}", title_justify="left")
    t.add_column("measure")
    t.add_column("value", justify="right")
    t.add_row("params", json.dumps(params_dict, sort_keys=True))
    t.add_row("prepare_s", f"{prepare_s:.4f}")
    t.add_row("compile_s (warm-up frame)", f"{compile_s:.4f}")
    t.add_row("frame_s", f"{frames.median:.4f}")
    for k, v in sorted(frames.counters.items()):
        t.add_row(f"counter {k}", f"{v:g}")
    console.print(t)
    console.print(f"wrote {out_path}")
    return 0
