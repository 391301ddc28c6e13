"""``vrbench scenarios``, ``schema`` and ``validate``."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from vrbench.cli import main

GOOD = """name = "good"
[data]
dataset = "marschner_lobb"
[classification]
domain = [0.0, 1.0]
opacity = [[0.49, 0.0], [0.51, 1.0]]
"""

BAD = """name = "bad"
[data]
dataset = "marschner_lobb"
[classification]
opacity = [[0.5, 0.0], [0.4, 1.0]]
lights = []
"""


@pytest.fixture
def files(tmp_path):
    (tmp_path / "good.toml").write_text(GOOD)
    (tmp_path / "bad.toml").write_text(BAD)
    (tmp_path / "typo.toml").write_text(GOOD.replace("marschner_lobb", "marschner_lob"))
    (tmp_path / "sweep.toml").write_text(
        'name = "s"\nscenarios = ["good.toml", "bad.toml"]\nmagnifications = [1]\n'
        'image_sizes = [16, -16]\n[[renderers]]\nname = "raycast"\n'
        'params = { step = [0.5, 1.0] }\n[[views]]\nname = "z"\ndirection = [0, 0, 1]\n')
    return tmp_path


def test_validate_ok_and_failing_files(files, capsys):
    assert main(["validate", str(files / "good.toml")]) == 0
    assert "OK" in capsys.readouterr().out
    code = main(["validate", str(files / "bad.toml"), str(files / "good.toml"),
                 str(files / "typo.toml"), str(files / "absent.toml")])
    out = capsys.readouterr().out
    assert code == 1
    assert "classification.opacity:" in out and "strictly increasing" in out
    assert "classification.lights: unknown field" in out
    assert "data.dataset:" in out and "Did you mean 'marschner_lobb'" in out
    assert "absent.toml: no such file" in out
    assert "4 file(s) checked, 3 with problems" in out  # it does not stop at the first


def test_validate_sweep_checks_its_scenarios(files, capsys):
    assert main(["validate", str(files / "sweep.toml")]) == 1
    out = capsys.readouterr().out
    assert "image_sizes[1]" in out
    # the sweep itself failed, so fix it and check the scenarios are looked at
    (files / "sweep.toml").write_text((files / "sweep.toml").read_text()
                                      .replace("16, -16", "16"))
    assert main(["validate", str(files / "sweep.toml")]) == 1
    out = capsys.readouterr().out
    assert "scenarios[1] (bad.toml)" in out and "strictly increasing" in out
    assert "scenarios[0]" not in out


def test_validate_sweep_checks_renderer_names_and_params(files, capsys):
    text = (files / "sweep.toml").read_text().replace("16, -16", "16").replace(
        '"good.toml", "bad.toml"', '"good.toml"')
    (files / "sweep.toml").write_text(text.replace("step = [0.5, 1.0]", "step = [0.5, -1.0]")
                                      + '[[renderers]]\nname = "raycats"\n')
    assert main(["validate", str(files / "sweep.toml")]) == 1
    out = capsys.readouterr().out
    assert "renderers[0].params.step: Input should be greater than or equal to 0.001" in out
    assert "renderers[1].name:" in out and "did you mean 'raycast'" in out


def test_validate_checks_rules_that_need_the_dataset(tmp_path, capsys):
    f = tmp_path / "g.toml"
    f.write_text('name = "g"\n[data]\ndataset = "fuel"\n[classification]\n'
                 'opacity = [[10, 0.0], [300, 1.0]]\n[shading]\nmodel = "phong"\n'
                 '[reconstruction]\ngradient = "analytic"\n')
    assert main(["validate", str(f)]) == 1
    out = capsys.readouterr().out
    assert "reconstruction.gradient: 'analytic' needs a procedural dataset" in out
    assert "classification.opacity: control point 1 at value 300" in out and "uint8" in out


def test_paper_files_validate(repo_root, capsys):
    files = sorted(str(p) for p in (repo_root / "scenarios" / "paper2000").glob("*.toml"))
    assert main(["validate", *files]) == 0, capsys.readouterr().out


def test_validate_exit_code_in_a_subprocess(files):
    run = subprocess.run([sys.executable, "-m", "vrbench.cli", "validate",
                          str(files / "bad.toml")], capture_output=True, text=True)
    assert run.returncode == 1 and "strictly increasing" in run.stdout
    run = subprocess.run([sys.executable, "-m", "vrbench.cli", "validate",
                          str(files / "good.toml")], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr


def test_help_imports_no_numba():
    code = ("import sys\nfrom vrbench.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "for argv in (['schema'], ['validate', sys.argv[1]], ['scenarios']):\n"
            "    main(argv)\n"
            "print('numba' in sys.modules)\n")
    run = subprocess.run([sys.executable, "-c", code, "/nonexistent.toml"],
                         capture_output=True, text=True)
    assert run.stdout.strip().splitlines()[-1] == "False", run.stdout + run.stderr


def test_scenarios_lists_paper_files(repo_root, capsys):
    code = main(["scenarios", "--json", "--root", str(repo_root / "scenarios" / "paper2000")])
    listing = json.loads(capsys.readouterr().out)
    assert code == 0 and listing["errors"] == []
    rows = {r["name"]: r for r in listing["scenarios"]}
    assert rows["paper2000/skull"]["dataset"] == "cthead"
    assert rows["paper2000/shockwave"]["mode"] == "unshaded"
    assert rows["paper2000/aneurism"]["mode"] == "shaded"
    assert sorted(s["name"] for s in listing["sweeps"]) == ["paper2000", "paper2000-figure2"]
    main(["scenarios", "--root", str(repo_root / "scenarios" / "paper2000")])
    text = capsys.readouterr().out
    assert "paper2000/fuel" in text and "DESCRIPTION" in text


def test_scenarios_reports_invalid_files(files, capsys):
    assert main(["scenarios", "--root", str(files)]) == 1
    captured = capsys.readouterr()
    assert "good" in captured.out and "bad.toml" in captured.err


def test_schema_prints_scenario_and_sweep_schemas(capsys):
    assert main(["schema"]) == 0
    scenario = json.loads(capsys.readouterr().out)
    assert scenario["title"] == "Scenario" and "classification" in scenario["properties"]
    assert main(["schema", "--sweep"]) == 0
    sweep = json.loads(capsys.readouterr().out)
    assert sweep["title"] == "Sweep" and "views" in sweep["properties"]


def test_validate_sweep_lists_unsupported_pairs_without_failing(files, capsys):
    (files / "persp.toml").write_text(GOOD.replace('name = "good"', 'name = "persp"')
                                      + '[camera]\nprojection = "perspective"\n')
    text = (files / "sweep.toml").read_text().replace("16, -16", "16").replace(
        '"good.toml", "bad.toml"', '"good.toml", "persp.toml"')
    (files / "sweep.toml").write_text(text + '[[renderers]]\nname = "volpack"\n')
    assert main(["validate", str(files / "sweep.toml")]) == 0
    out = capsys.readouterr().out
    lines = [ln.strip() for ln in out.splitlines() if "unsupported:" in ln]
    assert lines == ["unsupported: renderers[1] 'volpack' x persp.toml: camera.projection = "
                     "'perspective': volpack supports 'orthographic' only"]
