"""Every field a scenario can state means something: "model no more than a scene needs" cuts
both ways.

The test walks the scenario schema. Each leaf field must be either listed in
:data:`NOT_RENDERED` with the part of vrbench that reads it, or in :data:`VARIANTS` with a change
of its value that changes the image of a built-in renderer. A new schema field that nothing reads
fails :func:`test_every_schema_field_is_accounted_for` until it is given a reader.
"""

from __future__ import annotations

import copy
import typing

import numpy as np
import pytest
from pydantic import BaseModel

from vrbench.camera import Camera
from vrbench.datasets import load_volume
from vrbench.scenario import Scenario, scenario_from_dict

#: Fields no renderer reads, with what does read them.
NOT_RENDERED = {
    "schema_version": "scenario loader (the schema's version)",
    "name": "runner and report (the scenario's id)",
    "description": "`vrbench scenarios` (a person's text)",
    "data.dataset": "dataset registry (which volume)",
    "data.file": "dataset loaders (which volume)",
    "data.params": "procedural generators (tests/test_procedural.py)",
    "data.dims": "raw loader (tests/test_loaders.py)",
    "data.dtype": "raw loader (tests/test_loaders.py)",
    "data.endianness": "raw loader (tests/test_loaders.py)",
    "data.spacing": "dataset loaders; renderers see Volume.spacing (test_spacing_reaches_volume)",
    "background": "metrics and images: renderers return premultiplied RGBA, composited over the "
                  "background afterwards (tests/test_metrics.py)",
    "classification.domain": "scenario validation (control points must lie inside it) and the "
                             "renderers' lookup tables, which span it; control points are "
                             "absolute values, so by design it changes no image",
    "optical_model": "one model exists; renderers declare it in their capabilities",
    "reconstruction.value_filter": "one filter exists; renderers declare theirs in their traits",
}

#: Field -> (base scenario changes, variant changes): the variant differs from the base in that
#: field alone, so a renderer that reads it draws a different image.
VARIANTS: dict[str, tuple[dict, dict]] = {
    "classification.unit_distance": ({}, {"classification": {"unit_distance": 4.0}}),
    "classification.opacity": ({}, {"classification": {"opacity": [[0.4, 0.0], [0.6, 0.5]]}}),
    "classification.color": ({}, {"classification": {"color": [[0.0, 1.0, 0.2, 0.1]]}}),
    "shading.model": ({}, {"shading": {"model": "none", "ka": None, "kd": None, "ks": None,
                                       "ns": None, "ambient": None},
                           "lights": None, "reconstruction": {"gradient": None}}),
    "shading.ka": ({}, {"shading": {"ka": 0.5}}),
    "shading.kd": ({}, {"shading": {"kd": 0.2}}),
    "shading.ks": ({}, {"shading": {"ks": 0.0}}),
    "shading.ns": ({}, {"shading": {"ns": 2.0}}),
    "shading.ambient": ({}, {"shading": {"ambient": 0.2}}),
    "lights.direction": ({}, {"lights": [{"direction": [1.0, 0.5, 0.2]}]}),
    "lights.frame": ({"lights": [{"direction": [0.3, 0.2, 1.0]}]},
                     {"lights": [{"direction": [0.3, 0.2, 1.0], "frame": "world"}]}),
    "lights.color": ({}, {"lights": [{"color": [1.0, 0.3, 0.1]}]}),
    "lights.intensity": ({}, {"lights": [{"intensity": 0.4}]}),
    "reconstruction.gradient": ({}, {"reconstruction": {"gradient": "analytic"}}),
    "camera.projection": ({}, {"camera": {"projection": "perspective"}}),
    "camera.fov_deg": ({"camera": {"projection": "perspective"}},
                       {"camera": {"projection": "perspective", "fov_deg": 45.0}}),
    "camera.up": ({}, {"camera": {"up": [0.0, 1.0, 0.0]}}),
}

BASE = {
    "schema_version": 1,
    "name": "test/fields",
    # Marschner-Lobb: asymmetric, and it has an analytic gradient to switch to
    "data": {"dataset": "marschner_lobb", "params": {"resolution": 17}},
    "classification": {"domain": [0.0, 1.0], "opacity": [[0.45, 0.0], [0.55, 0.8]],
                       "color": [[0.0, 0.9, 0.8, 0.6], [1.0, 0.5, 0.7, 0.9]]},
    "shading": {"model": "phong"},
    "lights": [{"direction": [0.2, 0.4, 1.0]}],
    "reconstruction": {"gradient": "central_difference"},
}

#: Renderers of our own whose images must follow every field they support.
OWN_RENDERERS = {"raycast": {}, "reference": {"supersampling": 1, "step": 0.5}}
SIZE = 24


def _merge(base: dict, changes: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in changes.items():
        if value is None:
            out.pop(key, None)
        elif isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _model_of(annotation) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _model_of(arg)
        if found is not None:
            return found
    return None


def schema_leaves(model: type[BaseModel] = Scenario, prefix: str = "") -> list[str]:
    """Dotted paths of every leaf field (list items by their model's fields)."""
    leaves = []
    for name, info in model.model_fields.items():
        sub = _model_of(info.annotation)
        if sub is not None:
            leaves += schema_leaves(sub, f"{prefix}{name}.")
        else:
            leaves.append(prefix + name)
    return leaves


def test_every_schema_field_is_accounted_for():
    leaves = set(schema_leaves())
    unread = leaves - set(NOT_RENDERED) - set(VARIANTS)
    assert not unread, (f"scenario fields {sorted(unread)} have no reader: give each a renderer "
                        "that reads it (and a VARIANTS entry), or remove it from the schema")
    stale = (set(NOT_RENDERED) | set(VARIANTS)) - leaves
    assert not stale, f"{sorted(stale)} are no longer schema fields"


def test_spacing_reaches_volume():
    plain = scenario_from_dict(BASE)
    stretched = scenario_from_dict(_merge(BASE, {"data": {"spacing": [1.0, 1.0, 2.0]}}))
    assert load_volume(plain.data).spacing != load_volume(stretched.data).spacing


def _render(renderer_name: str, scenario: Scenario) -> np.ndarray | None:
    from vrbench.plugins import default_renderer_registry as default_registry

    cls = default_registry().get(renderer_name)
    volume = load_volume(scenario.data)
    reasons = _unsupported(cls, scenario)
    if reasons:
        return None
    camera = Camera.looking_at_volume((0.45, -0.6, 0.66), volume.shape, volume.spacing,
                                      projection=scenario.camera.projection,
                                      fov_deg=scenario.camera.fov_deg, up=scenario.camera.up)
    renderer = cls()
    prepared = renderer.prepare(volume, scenario, cls.make_params(OWN_RENDERERS[renderer_name]))
    return renderer.render(prepared, camera, SIZE, SIZE).image


def _unsupported(cls, scenario) -> list[str]:
    return cls.unsupported_reasons(scenario) or []


@pytest.mark.parametrize("renderer", sorted(OWN_RENDERERS))
@pytest.mark.parametrize("field", sorted(VARIANTS))
def test_changing_a_field_changes_the_image(field, renderer):
    base_changes, variant_changes = VARIANTS[field]
    base = scenario_from_dict(_merge(BASE, base_changes))
    variant = scenario_from_dict(_merge(_merge(BASE, base_changes), variant_changes))
    a, b = _render(renderer, base), _render(renderer, variant)
    if a is None or b is None:
        pytest.skip(f"{renderer} declares it cannot render one of the two scenes")
    diff = float(np.abs(a.astype(np.float64) - b).max())
    assert diff > 1e-3, (f"{renderer}: changing {field} left the image unchanged (max |diff| "
                         f"{diff:.2e}): the renderer does not read it")


def test_analytic_gradients_are_for_the_reference_only():
    """Scenes asking for analytic gradients are rendered by the reference alone; the others
    declare that they cannot honour the field."""
    from vrbench.plugins import default_renderer_registry as default_registry

    scene = scenario_from_dict(_merge(BASE, VARIANTS["reconstruction.gradient"][1]))
    assert _unsupported(default_registry().get("raycast"), scene)
    assert not _unsupported(default_registry().get("reference"), scene)


def test_reference_refuses_analytic_gradients_without_a_known_field():
    from vrbench.plugins import default_renderer_registry as default_registry

    cls = default_registry().get("reference")
    scene = scenario_from_dict(_merge(BASE, VARIANTS["reconstruction.gradient"][1]))
    volume = load_volume(scene.data)
    with pytest.raises(ValueError, match="analytic parameter is off"):
        cls().prepare(volume, scene, cls.make_params({"analytic": False}))
