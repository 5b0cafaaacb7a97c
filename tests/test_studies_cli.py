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
