"""Issue 16, item 3: every installed renderer keeps the kit's properties on random small scenes
and on the edge cases (vrbench.conformance_properties), through the same pytest fixtures a
third-party plugin author uses.

Bounded for CI: ``VRBENCH_PROPERTY_EXAMPLES`` random examples per renderer (default 10, a fixed
seed, so a run is repeatable) and the 2048x2048 image on a 3x3x3 volume, rendered once. A
reference renderer (``traits.reference``: it traces many rays per pixel by design) skips the
2048x2048 image unless ``VRBENCH_PROPERTY_LARGE=1``; reports/property/README.md gives its time.
"""

from __future__ import annotations

import os

import pytest

from vrbench.conformance_properties import LARGE_IMAGE_SIZE, PropertyCheckError, edge_cases
from vrbench.plugins import default_renderer_registry

EXAMPLES = int(os.environ.get("VRBENCH_PROPERTY_EXAMPLES", "10"))
LARGE_REFERENCE = os.environ.get("VRBENCH_PROPERTY_LARGE") == "1"

#: Known failures: (renderer, check) -> why. The test xfails, naming them, when only listed
#: checks fail; any other failure fails it, and so does a listed check that passes (stale).
KNOWN_FAILURES = {
    ("vtk-fixedpoint", "an all-opaque TF covers the centre pixel"):
        "VTK's vtkFixedPointVolumeRayCastMapper leaves the image empty where the volume "
        "covers under about 4 pixels across of it (1x1 and tiny images, thin volumes zoomed "
        "out): reports/property/README.md",
}


def _check(check_properties, name: str, **kwargs):
    """Run the property checks; a failure listed in KNOWN_FAILURES (and nothing else) xfails."""
    known = {c: why for (r, c), why in KNOWN_FAILURES.items() if r == name}
    try:
        report = check_properties(name, **kwargs)
    except PropertyCheckError as exc:
        failed = {f.check for f in exc.report.failures}
        if not failed <= set(known):
            raise
        pytest.xfail(f"known failure of {name}: {'; '.join(known[f] for f in failed)}\n{exc}")
    fixed = [c for c in known if c in report.passed]
    assert not fixed, f"{name} now passes {fixed}: remove it from KNOWN_FAILURES"
    return report


def test_renderer_keeps_its_properties(vrbench_renderer_name, vrbench_check_renderer_properties):
    report = _check(vrbench_check_renderer_properties, vrbench_renderer_name,
                    max_examples=EXAMPLES, large_images=False)
    assert report.examples >= EXAMPLES
    assert report.edge_cases == len(edge_cases(large_images=False))
    # degenerate volumes: refused with a ValueError, or rendered; never both missing
    assert "1x1x1 volume" in " ".join(report.refused) or report.frames > 0


def test_renderer_renders_a_large_image(vrbench_renderer_name,
                                        vrbench_check_renderer_properties):
    cls = default_renderer_registry().get(vrbench_renderer_name)
    if getattr(cls.traits, "reference", False) and not LARGE_REFERENCE:
        pytest.skip(f"{vrbench_renderer_name} is a reference renderer (many rays per pixel): "
                    f"its {LARGE_IMAGE_SIZE}x{LARGE_IMAGE_SIZE} image takes minutes; set "
                    "VRBENCH_PROPERTY_LARGE=1 to run it")
    large = [c for c in edge_cases() if c.width == LARGE_IMAGE_SIZE]
    report = _check(vrbench_check_renderer_properties, vrbench_renderer_name, max_examples=0,
                    include_edge_cases=False, cases=large)
    assert report.frames == 1
    assert "image shape is (height, width, 4)" in report.passed
