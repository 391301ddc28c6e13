"""Planning a sweep: expand it into groups and cases, and reject anything wrong before work.

A *case* is one (renderer, parameter point, scenario, view, magnification, image size). Cases
sharing a (renderer, parameter point, scenario) form a :class:`Group`. Planning validates
renderer names and parameters (a mistake raises :class:`RunError` before anything runs) and
finds, without loading any volume or importing any kernel, the groups that cannot run here:
a renderer that is not installed (``Renderer.unavailable_reason``, the group's ``unavailable``)
and a scene beyond the renderer's declared capabilities (``Renderer.unsupported_reasons``, the
group's ``unsupported``). Those cases are recorded as ``skipped`` and ``unsupported``.

A *timing-only* plan (the sweep's ``reference = false``, or ``vrbench run --no-reference``)
has no reference renderer (``Plan.reference_renderer`` is None) and says why in
``Plan.reference_off``; its cases are timed and get no error metrics.
"""

from __future__ import annotations

import fnmatch
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from vrbench.case_images import hashed_image_folder, image_folder
from vrbench.results import canonical_json


class RunError(RuntimeError):
    """A sweep that cannot be run as asked (unknown renderer, mismatched resume, ...)."""


# -- the plan -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """One measurement: a camera and image size inside a :class:`Group`."""

    view: str
    direction: tuple[float, float, float]
    magnification: float
    width: int
    height: int


@dataclass
class Group:
    """The cases of one (renderer, parameter point, scenario)."""

    renderer: str
    params: dict[str, Any]          # validated, defaults filled in (JSON-friendly)
    params_json: str
    scenario_file: Path
    scenario: Any                   # vrbench.scenario.Scenario
    cases: list[Case]
    repeats: int
    #: Why the renderer cannot render this scenario (its capabilities), empty when it can.
    unsupported: tuple[str, ...] = ()
    #: The renderer's install hint when it is not installed here, else None.
    unavailable: str | None = None
    #: The folder under ``images/<scenario>/`` its images go to
    #: (:func:`vrbench.case_images.image_folder`); empty: derived from the parameters.
    image_folder: str = ""

    def key(self, case: Case) -> tuple:
        """The results-table key of ``case``."""
        return (self.scenario.name, self.renderer, self.params_json, case.view,
                float(case.magnification), int(case.width), int(case.height))


@dataclass
class Plan:
    """A sweep expanded into groups, validated before any work starts."""

    sweep: Any
    sweep_file: Path
    sweep_hash: str
    groups: list[Group]
    reference_renderer: str | None  #: None in a timing-only plan
    reference_params: dict[str, Any]
    quick: bool
    baseline: str | None = None  #: the report's baseline renderer (``[report] baseline``)
    #: Why the plan has no reference (a timing-only run), else None.
    reference_off: str | None = None
    #: The reference parameters the sweep sets (the rest are defaults): its preview folder name.
    reference_named: tuple[str, ...] = ()

    @property
    def n_cases(self) -> int:
        """Number of cases in the plan."""
        return sum(len(g.cases) for g in self.groups)


@dataclass(frozen=True)
class Selection:
    """A subset of a sweep's views, magnifications and image sizes (``vrbench run`` options).

    ``views`` are view names or shell-style patterns (``random-*``); ``sizes`` are image widths
    as the sweep lists them. ``None`` keeps everything.
    """

    views: tuple[str, ...] | None = None
    magnifications: tuple[float, ...] | None = None
    sizes: tuple[int, ...] | None = None

    def describe(self) -> dict[str, Any]:
        """JSON-friendly form, recorded in the run manifest."""
        return {"views": list(self.views) if self.views else None,
                "magnifications": list(self.magnifications) if self.magnifications else None,
                "sizes": list(self.sizes) if self.sizes else None}

    def apply(self, views, mags, sizes, sweep_file):
        """Filter the sweep's lists; raise :class:`RunError` when a filter matches nothing."""
        if self.views:
            kept = [v for v in views if any(fnmatch.fnmatchcase(v.name, pat) for pat in self.views)]
            if not kept:
                raise RunError(f"--views {','.join(self.views)} matches no view of sweep "
                               f"{sweep_file}; its views are {', '.join(v.name for v in views)}")
            views = kept
        if self.magnifications:
            missing = [m for m in self.magnifications if m not in mags]
            if missing:
                raise RunError(f"--magnifications {missing} not in sweep {sweep_file}; its "
                               f"magnifications are {mags}")
            mags = [m for m in mags if m in self.magnifications]
        if self.sizes:
            missing = [n for n in self.sizes if n not in [w for w, _ in sizes]]
            if missing:
                raise RunError(f"--sizes {missing} not in sweep {sweep_file}; its image sizes "
                               f"are {[w for w, _ in sizes]}")
            sizes = [s for s in sizes if s[0] in self.sizes]
        return views, mags, sizes


def _size_pair(size) -> tuple[int, int]:
    if isinstance(size, int | np.integer):
        return int(size), int(size)
    w, h = size
    return int(w), int(h)


def check_renderer_names(names: Sequence[str], registry, *, what: str = "the sweep") -> None:
    """Raise :class:`RunError` naming unknown renderers and the installed ones."""
    known = registry.names()
    unknown = [n for n in names if n not in known]
    if unknown:
        raise RunError(
            f"unknown renderer{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(repr(n) for n in unknown)} in {what}. Available renderers: "
            f"{', '.join(known) if known else '(none installed)'}. "
            "Run `vrbench plugins` to see their status.")


def _params_json_dict(params_model) -> dict[str, Any]:
    return json.loads(canonical_json(params_model.model_dump(mode="json")))


def plan_sweep(sweep, sweep_file, *, registry, quick: bool = False,
               renderers: Sequence[str] | None = None, selection: Selection | None = None,
               reference: bool = True) -> Plan:
    """Expand a sweep into groups and cases, rejecting anything wrong before work starts.

    Parameters
    ----------
    sweep : vrbench.sweep.Sweep
        The loaded sweep.
    sweep_file : path
        Where it was loaded from (for messages; scenario paths come from
        ``sweep.scenario_paths()``).
    registry : vrbench.plugins.RendererRegistry
        Where renderers are looked up.
    quick : bool
        First view, first magnification, smallest image size, one repeat.
    renderers : sequence of str, optional
        Run only these of the sweep's renderers.
    selection : Selection, optional
        Run only some of the sweep's views, magnifications and image sizes.
    reference : bool
        False: a timing-only plan (``vrbench run --no-reference``), as is every plan of a
        sweep with ``reference = false``; its reference renderer is not looked up.

    Raises
    ------
    RunError
        An unknown renderer (sweep, reference or ``renderers``), a renderer outside the sweep,
        parameters a renderer rejects, or a selection that matches nothing in the sweep.
    vrbench.scenario.ScenarioError
        A scenario file that does not validate.
    """
    from vrbench.plugins import PluginError
    from vrbench.scenario import load_scenario
    from vrbench.sweep import sweep_hash

    sweep_file = Path(sweep_file)
    sweep_names = [r.name for r in sweep.renderers]
    check_renderer_names(sweep_names, registry, what=f"sweep {sweep_file}")
    reference_off = timing_only_reason(sweep, reference)
    if reference_off is None:
        check_renderer_names([sweep.reference.renderer], registry,
                             what=f"the reference of sweep {sweep_file}")
    selected = sweep_names
    if renderers:
        check_renderer_names(renderers, registry, what="--renderers")
        outside = [n for n in renderers if n not in sweep_names]
        if outside:
            raise RunError(f"--renderers names {', '.join(map(repr, outside))}, which sweep "
                           f"{sweep_file} does not list; its renderers are "
                           f"{', '.join(sweep_names)} (add a [[renderers]] entry to the sweep)")
        selected = [n for n in sweep_names if n in renderers]

    ref_params: dict[str, Any] = dict(sweep.reference.params or {})
    try:
        if reference_off is None:
            ref_cls = registry.get(sweep.reference.renderer)
            ref_params = _params_json_dict(ref_cls.make_params(ref_params))
        else:
            ref_params = {}
    except PluginError:
        pass  # recorded per case as a reference error
    except Exception as exc:
        raise RunError(f"sweep {sweep_file}: reference parameters {ref_params} are not valid "
                       f"for {sweep.reference.renderer!r}: {exc}") from None

    views = list(sweep.views)
    mags = list(sweep.magnifications)
    sizes = [_size_pair(s) for s in sweep.image_sizes]
    repeats = int(sweep.repeats)
    if selection is not None:
        views, mags, sizes = selection.apply(views, mags, sizes, sweep_file)
    if quick:
        views, mags = views[:1], mags[:1]
        sizes = [min(sizes, key=lambda s: s[0] * s[1])]
        repeats = 1
    cases = [Case(v.name, tuple(float(x) for x in v.direction), float(m), w, h)
             for v in views for m in mags for (w, h) in sizes]

    scenarios = [(path, load_scenario(path)) for path in sweep.scenario_paths()]

    groups = []
    for spec in sweep.renderers:
        if spec.name not in selected:
            continue
        points = spec.param_grid()
        try:
            cls = registry.get(spec.name)
        except PluginError:
            cls = None  # a broken plugin: its cases are recorded with the load error
        unavailable = renderer_unavailable(cls) if cls is not None else None
        for point in points:
            if cls is not None:
                try:
                    params = _params_json_dict(cls.make_params(point))
                except Exception as exc:
                    raise RunError(f"sweep {sweep_file}: parameters {point} are not valid for "
                                   f"renderer {spec.name!r}: {exc}") from None
            else:
                params = json.loads(canonical_json(point))
            folder = image_folder(spec.name, params, named=spec.params)
            for path, scen in scenarios:
                unsupported = () if cls is None else renderer_unsupported(cls, scen)
                groups.append(Group(spec.name, params, canonical_json(params), path, scen,
                                    list(cases), repeats, unsupported, unavailable, folder))
    _unique_image_folders(groups)
    # one volume at a time: order groups by scenario (stable within a scenario)
    order = {p: i for i, (p, _) in enumerate(scenarios)}
    groups.sort(key=lambda g: order[g.scenario_file])
    return Plan(sweep, sweep_file, sweep_hash(sweep), groups,
                sweep.reference.renderer if reference_off is None else None,
                ref_params, quick, sweep_baseline(sweep), reference_off,
                tuple(sweep.reference.params or ()))


def _unique_image_folders(groups: list[Group]) -> None:
    """Give every (renderer, parameter point) its own image folder: points whose readable
    names clash (two sweep entries of one renderer naming different parameters) get the
    hash-named folder instead."""
    points: dict[str, set[str]] = {}
    for g in groups:
        points.setdefault(g.image_folder, set()).add(f"{g.renderer}\0{g.params_json}")
    for g in groups:
        if len(points[g.image_folder]) > 1:
            g.image_folder = hashed_image_folder(g.renderer, g.params)


def adopt_image_folders(groups: list[Group], rows: pd.DataFrame) -> int:
    """Point each group at the image folder its finished cases already use (a resumed run).

    A run directory written before readable folder names (or under other naming rules)
    keeps one folder per (renderer, parameter point) when it is resumed: the folder is read
    from the ``image`` column of its rows. Returns how many groups changed folder.
    """
    if rows is None or not len(rows) or "image" not in rows.columns:
        return 0
    used: dict[tuple[str, str, str], str] = {}
    for scen, renderer, params, image in zip(rows["scenario"], rows["renderer"],
                                             rows["params"], rows["image"], strict=True):
        if isinstance(image, str) and image:
            used.setdefault((str(scen), str(renderer), str(params)), Path(image).parent.name)
    changed = 0
    for g in groups:
        folder = used.get((g.scenario.name, g.renderer, g.params_json))
        if folder and folder != g.image_folder:
            g.image_folder = folder
            changed += 1
    return changed


#: Start of every timing-only reason (:func:`timing_only_reason`), so a reader of a results
#: table can tell references that were turned off from references that failed.
TIMING_ONLY = "timing-only run"


def timing_only_reason(sweep, reference: bool = True) -> str | None:
    """Why a run of ``sweep`` has no references (its ``reference = false``, or
    ``reference=False`` from ``--no-reference``), or None when it has them."""
    spec = getattr(sweep, "reference", None)
    if spec is not None and not getattr(spec, "enabled", True):
        return (f"{TIMING_ONLY} (the sweep says `reference = false`): frame times only, no "
                "reference images and no error metrics")
    if not reference:
        return (f"{TIMING_ONLY} (vrbench run --no-reference): frame times only, no reference "
                "images and no error metrics")
    return None


def sweep_baseline(sweep) -> str | None:
    """The sweep's report baseline (``[report] baseline``, else its first renderer)."""
    baseline = getattr(sweep, "baseline", None)
    if baseline is not None:
        return baseline
    return sweep.renderers[0].name if getattr(sweep, "renderers", None) else None


def renderer_unavailable(cls) -> str | None:
    """``cls.unavailable_reason()`` on one line; a raising check is itself the reason."""
    try:
        reason = cls.unavailable_reason()
    except Exception as exc:  # the contract says it must not raise; report, don't crash
        reason = f"unavailable_reason() raised {type(exc).__name__}: {exc}"
    return None if reason is None else " ".join(str(reason).split())


def renderer_unsupported(cls, scenario, spacing=None) -> tuple[str, ...]:
    """Why ``cls`` cannot render ``scenario`` (its capabilities), empty when it can.

    A renderer whose check raises is not second-guessed here: the run records the error when
    it gets to the cases.
    """
    check = getattr(cls, "unsupported_reasons", None)
    if check is None:  # not a vrbench.renderer.Renderer subclass; loading reports that
        return ()
    try:
        reasons = check(scenario, spacing=spacing)
    except Exception:  # a broken check: the cases run, and fail with the renderer's own error
        return ()
    return tuple(str(r) for r in reasons or ())
