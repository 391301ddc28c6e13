"""The held-out scenes of issue 18 (``scenarios/heldout``): valid, and on volumes that no other
shipped scenario uses, so that speed measured on them is not speed tuned on the paper scenes."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from vrbench.commands.scenarios import is_sweep
from vrbench.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
HELDOUT = sorted((SCENARIOS / "heldout").glob("*.toml"))


def _other_scenarios():
    """Every shipped scenario file outside ``heldout`` (sweep files excepted)."""
    out = []
    for path in sorted(SCENARIOS.rglob("*.toml")):
        if path.parent.name == "heldout" or is_sweep(tomllib.loads(path.read_text())):
            continue
        out.append(path)
    return out


def test_the_three_held_out_scenes_exist():
    assert [p.stem for p in HELDOUT] == ["engine", "hydrogen_atom", "tooth"]


@pytest.mark.parametrize("path", HELDOUT, ids=lambda p: p.stem)
def test_held_out_scene_is_valid_and_translucent(path):
    sc = load_scenario(path)
    alphas = [a for _, a in sc.classification.opacity]
    # translucent somewhere: some control point strictly between 0 and 0.5
    assert any(0.0 < a < 0.5 for a in alphas), f"{path.name}: no translucent opacity"


def test_held_out_volumes_are_used_by_no_other_scenario():
    others = _other_scenarios()
    assert len(others) >= 6  # the paper scenes and the procedural ones at least
    used = {load_scenario(p).data.dataset for p in others}
    held = {load_scenario(p).data.dataset for p in HELDOUT}
    assert held and not held & used, f"held-out volumes also used elsewhere: {held & used}"
