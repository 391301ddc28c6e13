"""Declared capabilities: the vocabularies follow the schema, each rule gives a reason, and the
built-in renderers declare what they do."""

from __future__ import annotations

from typing import get_args

import pytest
from pydantic import ValidationError

from vrbench.capabilities import (
    Capabilities,
    GradientKind,
    LightFrame,
    OpticalModel,
    Projection,
    ShadingModel,
    ValueFilter,
)
from vrbench.scenario import (
    CameraSpec,
    Light,
    Reconstruction,
    Scenario,
    Shading,
    scenario_from_dict,
)


def scene(**extra) -> Scenario:
    raw = {"name": "t/caps", "data": {"dataset": "sphere_shell", "params": {"resolution": 8}},
           "classification": {"domain": [0, 1], "opacity": [[0.1, 0.0], [1.0, 0.5]]}}
    raw.update(extra)
    return scenario_from_dict(raw)


SHADED = {"shading": {"model": "phong"}}


def _literal_values(model, field):
    ann = model.model_fields[field].annotation
    args = [a for a in get_args(ann) if a is not type(None)]
    if args and get_args(args[0]):  # Optional[Literal[...]]
        args = list(get_args(args[0]))
    return {str(a) for a in args}


@pytest.mark.parametrize("enum,model,field", [
    (Projection, CameraSpec, "projection"),
    (ShadingModel, Shading, "model"),
    (OpticalModel, Scenario, "optical_model"),
    (GradientKind, Reconstruction, "gradient"),
    (ValueFilter, Reconstruction, "value_filter"),
    (LightFrame, Light, "frame"),
])
def test_each_vocabulary_is_the_schema_fields(enum, model, field):
    assert {e.value for e in enum} == _literal_values(model, field)


def test_the_defaults_accept_an_ordinary_scene_shaded_or_not():
    caps = Capabilities()
    assert caps.unsupported_reasons(scene()) is None
    assert caps.unsupported_reasons(scene(**SHADED)) is None
    assert caps.unsupported_reasons(scene(camera={"projection": "perspective"})) is None


@pytest.mark.parametrize("caps,extra,needle", [
    (Capabilities(projections={Projection.ORTHOGRAPHIC}), {"camera": {"projection":
                                                                      "perspective"}},
     "camera.projection = 'perspective': volpack supports 'orthographic' only"),
    (Capabilities(shading_models={ShadingModel.NONE}), SHADED,
     "shading.model = 'phong': volpack supports 'none' only"),
    (Capabilities(max_lights=1), dict(SHADED, lights=[{}, {"direction": [1, 0, 0]}]),
     "lights: 2 lights, volpack supports at most 1"),
    (Capabilities(light_frames={LightFrame.EYE}), dict(SHADED, lights=[{"frame": "world"}]),
     "lights[].frame = 'world'"),
    (Capabilities(coloured_lights=False), dict(SHADED, lights=[{"color": [1, 0.5, 0.5]}]),
     "coloured light"),
    (Capabilities(), dict(SHADED, reconstruction={"gradient": "analytic"}),
     "reconstruction.gradient = 'analytic': volpack supports 'central_difference' only"),
    (Capabilities(colour_transfer=False),
     {"classification": {"domain": [0, 1], "opacity": [[0.1, 0.0], [1.0, 0.5]],
                         "color": [[0, 1, 0, 0], [1, 0, 0, 1]]}}, "classification.color"),
])
def test_each_unsupported_feature_is_named(caps, extra, needle):
    reasons = caps.unsupported_reasons(scene(**extra), renderer="volpack")
    assert reasons is not None and len(reasons) == 1 and needle in reasons[0], reasons


def test_a_constant_colour_and_grey_lights_pass_the_strict_checks():
    caps = Capabilities(colour_transfer=False, coloured_lights=False)
    assert caps.unsupported_reasons(scene(**dict(SHADED, lights=[{"color": [0.5] * 3}]))) is None


def test_anisotropic_spacing_from_the_scene_or_the_loaded_volume():
    caps = Capabilities(anisotropic_spacing=False)
    data = {"dataset": "sphere_shell", "params": {"resolution": 8}, "spacing": [1, 1, 2]}
    assert "data.spacing" in caps.unsupported_reasons(scene(data=data))[0]
    assert caps.unsupported_reasons(scene()) is None  # spacing unknown before loading
    assert caps.unsupported_reasons(scene(), spacing=(1.0, 1.0, 1.5)) is not None
    assert caps.unsupported_reasons(scene(), spacing=(2.0, 2.0, 2.0)) is None


def test_lights_of_an_unshaded_renderer_are_not_reported_twice():
    caps = Capabilities(shading_models={ShadingModel.NONE}, max_lights=1)
    reasons = caps.unsupported_reasons(scene(**dict(SHADED, lights=[{}, {}])))
    assert len(reasons) == 1 and "shading.model" in reasons[0]


def test_capabilities_reject_unknown_names_and_empty_sets():
    with pytest.raises(ValidationError):
        Capabilities(projections={"fisheye"})
    with pytest.raises(ValidationError):
        Capabilities(projections=set())
    with pytest.raises(ValidationError):
        Capabilities(max_light=3)


def test_builtin_declarations():
    from vrbench_renderers.raycast import RaycastRenderer
    from vrbench_renderers.reference import ReferenceRenderer
    from vrbench_renderers.volpack import VolPackRenderer
    from vrbench_renderers.vtk_fixedpoint import VTKFixedPointRenderer

    persp = scene(camera={"projection": "perspective"})
    assert VolPackRenderer.unsupported_reasons(persp) == [
        "camera.projection = 'perspective': volpack supports 'orthographic' only"]
    for cls in (RaycastRenderer, ReferenceRenderer, VTKFixedPointRenderer):
        assert cls.unsupported_reasons(persp) is None, cls.name
    analytic = scene(**dict(SHADED, reconstruction={"gradient": "analytic"}))
    assert ReferenceRenderer.unsupported_reasons(analytic) is None
    assert RaycastRenderer.unsupported_reasons(analytic) is not None
    seven = scene(**dict(SHADED, lights=[{}] * 7))
    assert VolPackRenderer.unsupported_reasons(seven) is not None
    assert RaycastRenderer.unsupported_reasons(seven) is None
    assert ReferenceRenderer.reference_tolerance > 0 and ReferenceRenderer.traits.reference
    assert RaycastRenderer.reference_tolerance is None


def test_mip_declares_that_it_does_not_shade():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "plugins" / "vrbench-mip"))
    try:
        from vrbench_mip import MIPRenderer
    finally:
        sys.path.pop(0)
    assert MIPRenderer.unsupported_reasons(scene()) is None
    reasons = MIPRenderer.unsupported_reasons(scene(**SHADED))
    assert reasons == ["shading.model = 'phong': mip supports 'none' only"]
