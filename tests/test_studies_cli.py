"""Every study on the command line: one ``--out`` convention, the exit codes of the CLI, and
a bad ``--set`` answered with exit 2 naming it before anything runs."""

import importlib
import re
from pathlib import Path

import pytest

from studies import STUDIES

ROOT = Path(__file__).resolve().parents[1]
#: what each study needs besides --set to get as far as reading it
ARGS = {"accuracy": ["turek_hron"], "bench": ["turek_hron"], "step_cost": ["missing.h5"],
        "orderings": ["turek_hron"],
        "variants": ["turek_hron", "--variant", "k2:order=2"]}
#: the studies that take no --set (their cases are fixed): argparse refuses it
WITHOUT_SET = {"stability", "validation"}


def test_every_study_script_is_listed():
    scripts = {p.stem for p in (ROOT / "studies").glob("*.py")
               if re.search(r"^def main\(", p.read_text(), re.M)} - {"__init__"}
    assert scripts == set(STUDIES)


@pytest.mark.parametrize("setting, named", [("no_such_parameter=1", "no_such_parameter"),
                                            ("no_equals_sign", "no_equals_sign")])
@pytest.mark.parametrize("study", STUDIES)
def test_a_bad_set_exits_2_naming_it_before_anything_runs(study, setting, named, tmp_path,
                                                          capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # whatever a study writes lands here
    module = importlib.import_module(f"studies.{study}")
    argv = [*ARGS.get(study, []), "--set", setting]
    try:
        code = module.main(argv)
    except SystemExit as exit:  # argparse: a study without --set
        code = exit.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert (f"'{named}'" if study not in WITHOUT_SET else "unrecognized arguments: --set") in err
    assert "Traceback" not in err
    assert not any(tmp_path.iterdir()), "wrote output before refusing the input"


@pytest.mark.parametrize("study", STUDIES)
def test_the_study_is_named_as_invoked(study, capsys):
    module = importlib.import_module(f"studies.{study}")
    with pytest.raises(SystemExit):
        module.main(["--help"], prog=f"fsi-workbench study {study}")
    assert capsys.readouterr().out.startswith(f"usage: fsi-workbench study {study}")


@pytest.mark.parametrize("argv, named", [
    (["--tolerances", "1e-3,x"], "'--tolerances'"),
    (["--tolerances", "0"], "'--tolerances'"),
    (["--tolerances", "1e-3", "--tolerance-rung", "k9"], "'--tolerance-rung'"),
    (["--rungs", "k9"], "'--rungs'")])
def test_the_accuracy_studys_tolerance_ladder_refuses_bad_input(argv, named, tmp_path, capsys,
                                                                monkeypatch):
    monkeypatch.chdir(tmp_path)
    from studies import accuracy

    assert accuracy.main(["robotic_fish", *argv]) == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err
    assert not any(tmp_path.iterdir())


def test_the_benchmark_quotes_an_unsteady_runs_cost_per_simulated_second(tmp_path, capsys):
    """Rows written before they carried the simulated time get it from the case's end
    time (or the run's own), and a steady case has none."""
    import json

    from studies import bench

    rows = [{"case": "FSI3", "quantity": "uy_A_amplitude", "value": 0.0347, "ref_2006": None,
             "ref_fine": None, "rel_error": None, "wall_time_s": 650.0, "ndof": 1, "steps": 1,
             "newton_per_step": 2.0, "factorizations_per_step": 0.5, "step_cost_ratio": 11.0,
             "status": "succeeded", "params": {"case": "FSI3", "end_time": 0.0}},
            {"case": "FSI2", "quantity": "uy_A_amplitude", "value": 0.08, "ref_2006": None,
             "ref_fine": None, "rel_error": None, "wall_time_s": 100.0, "ndof": 1, "steps": 1,
             "newton_per_step": 2.0, "factorizations_per_step": 0.5, "step_cost_ratio": 9.0,
             "status": "succeeded", "params": {"case": "FSI2", "end_time": 4.0}},
            {"case": "FSI1", "quantity": "drag", "value": 14.3, "ref_2006": None,
             "ref_fine": None, "rel_error": None, "wall_time_s": 10.0, "ndof": 1, "steps": 1,
             "newton_per_step": None, "factorizations_per_step": None, "step_cost_ratio": None,
             "status": "succeeded", "params": {"case": "FSI1"}}]
    path = tmp_path / "old.json"
    path.write_text(json.dumps(rows))
    out = tmp_path / "new.json"
    assert bench.main(["turek_hron", "--from-json", str(path), "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert "wall/sim s" in table
    written = {r["case"]: r for r in json.loads(out.read_text())}
    assert written["FSI3"]["simulated_s"] == 6.5  # the case's default end time
    assert written["FSI3"]["wall_per_simulated_s"] == pytest.approx(100.0)
    assert written["FSI2"]["wall_per_simulated_s"] == pytest.approx(25.0)  # the run's own
    assert written["FSI1"]["wall_per_simulated_s"] is None
