"""``vrbench render SCENARIO --renderer R -o FILE``: render one image and print its timings."""

from __future__ import annotations

import json
import sys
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
    """Render one view of a scenario with one renderer and write an EXR or PNG.

    Timed as everywhere in vrbench (:mod:`vrbench.timing`): ``prepare``, one warm-up render
    (``compile_s``), then ``--repeats`` timed renders; the image written is the last one.
    """
    from rich.console import Console
    from rich.table import Table

    from vrbench.config import data_dir
    from vrbench.measuring import check_output, colour_gain, counters_of, error_text, make_camera
    from vrbench.planning import renderer_unavailable, renderer_unsupported
    from vrbench.plugins import PluginError, default_renderer_registry
    from vrbench.scenario import ScenarioError, load_scenario
    from vrbench.timing import measure
    from vrbench.views import resolve_view

    out_path = Path(args.output)
    suffix = out_path.suffix.lower()
    if suffix not in (".exr", ".png"):
        print(f"vrbench render: --output {out_path} must end in .exr or .png", file=sys.stderr)
        return 2
    repeats = int(getattr(args, "repeats", 1) or 1)
    if out_path.is_dir():
        print(f"vrbench render: --output {out_path} is a folder; name an image file in it "
              "(e.g. image.exr)", file=sys.stderr)
        return 2
    problem = _option_problem(args.size, args.magnification, repeats)
    if problem:
        print(f"vrbench render: {problem}", file=sys.stderr)
        return 2
    try:
        cls = default_renderer_registry().get(args.renderer)
        reason = renderer_unavailable(cls)
        if reason is not None:
            raise PluginError(f"renderer {args.renderer!r} is unavailable here: {reason}")
        params = cls.make_params(parse_params(args.param, cls.Params))
        scenario = load_scenario(args.scenario)
        unsupported = renderer_unsupported(cls, scenario)
        if unsupported:
            raise PluginError(f"renderer {args.renderer!r} cannot render {args.scenario}: "
                              + "; ".join(unsupported) + " (see its capabilities in "
                              "`vrbench plugins`)")
        view_name, direction = resolve_view(args.view)
    except (PluginError, ScenarioError, ParamError) as exc:
        print(f"vrbench render: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:  # a params model or view resolver rejection
        print(f"vrbench render: {error_text(exc)}", file=sys.stderr)
        return 2

    from vrbench.datasets import load_volume

    try:
        volume = load_volume(scenario.data, data_dir=data_dir(args.data_dir))
    except Exception as exc:
        print(f"vrbench render: cannot load the volume of {args.scenario}: {error_text(exc)}",
              file=sys.stderr)
        return 2
    unsupported = renderer_unsupported(cls, scenario, volume.spacing)
    if unsupported:
        print(f"vrbench render: renderer {args.renderer!r} cannot render {args.scenario}: "
              + "; ".join(unsupported), file=sys.stderr)
        return 2
    size = int(args.size)
    try:
        camera = make_camera(scenario, volume, direction, args.magnification)
        m = measure(cls(), volume, scenario, params, camera, size, size, repeats)
        image = check_output(m.output, size, size, args.renderer, colour_gain(scenario))
        counters = counters_of(m.output)
    except MemoryError:
        print(f"vrbench render: out of memory rendering {size}x{size} with {args.renderer!r}; "
              "use a smaller --size", file=sys.stderr)
        return 2
    except Exception as exc:
        from vrbench.volume import volume_write_error

        exc = volume_write_error(exc, args.renderer, "prepare or render") or exc
        print(f"vrbench render: renderer {args.renderer!r} failed on {args.scenario}: "
              f"{error_text(exc)}", file=sys.stderr)
        return 2
    params_dict = params.model_dump(mode="json")

    try:
        _write(out_path, suffix, image, scenario, args, params_dict, view_name, direction,
               size, camera, m, counters)
    except OSError as exc:
        print(f"vrbench render: cannot write {out_path}: {exc.strerror or exc} (choose another "
              "--output)", file=sys.stderr)
        return 2

    from rich.markup import escape

    console = Console()
    t = Table(title=escape(f"{args.renderer} on {scenario.name}, view {view_name}, "
              f"{size}x{size}, magnification {args.magnification:g}"), title_justify="left")
    t.add_column("measure")
    t.add_column("value", justify="right")
    t.add_row("params", escape(json.dumps(params_dict, sort_keys=True)))
    t.add_row("prepare_s", f"{m.prepare_s:.4f}")
    t.add_row("compile_s (warm-up render)", f"{m.compile_s:.4f}")
    t.add_row(f"frame_s (median of {m.frames.repeats})", f"{m.frames.median:.4f}")
    if m.frames.repeats > 1:
        t.add_row("frame_s min", f"{m.frames.min:.4f}")
        t.add_row("frame_s spread (max - min)", f"{m.frames.spread:.4f}")
    for k, v in sorted(counters.items()):
        t.add_row(escape(f"counter {k}"), f"{v:g}")
    console.print(t)
    console.print(escape(f"wrote {out_path}"))
    return 0


def _option_problem(size, magnification, repeats) -> str | None:
    """What is wrong with ``--size``, ``--magnification`` and ``--repeats``, or ``None``."""
    import math

    from vrbench.sweep import MAX_IMAGE_SIZE, MAX_MAGNIFICATION, MAX_REPEATS

    if not 1 <= size <= MAX_IMAGE_SIZE:
        return f"--size {size} must lie in [1, {MAX_IMAGE_SIZE}]"
    if not (math.isfinite(magnification) and 0 < magnification <= MAX_MAGNIFICATION):
        return f"--magnification {magnification} must lie in (0, {MAX_MAGNIFICATION:g}]"
    if not 1 <= repeats <= MAX_REPEATS:
        return f"--repeats {repeats} must lie in [1, {MAX_REPEATS}]"
    return None


def _write(out_path, suffix, image, scenario, args, params_dict, view_name, direction, size,
           camera, m, counters) -> None:
    from vrbench.imageio import write_exr, write_png

    out_path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".exr":
        write_exr(out_path, image, {
            "scenario": scenario.name, "scenario_file": str(args.scenario),
            "renderer": args.renderer, "params": params_dict, "view": view_name,
            "view_direction": list(direction), "magnification": float(args.magnification),
            "width": size, "height": size, "camera": camera.describe(),
            "view_matrix": camera.view_matrix().ravel().tolist(), "prepare_s": m.prepare_s,
            "compile_s": m.compile_s, **m.frames.columns(), "counters": counters})
    else:
        write_png(out_path, image, scenario.background)
