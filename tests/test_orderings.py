"""studies.orderings: a scene's Jacobian factorised under each ordering, side by side."""

import json

import pytest

from workbench import linalg


def test_each_ordering_is_timed_and_the_variable_is_left_as_it_was(tmp_path, monkeypatch):
    if not linalg.solver_available("pardiso"):
        pytest.skip("pardiso is not available here")
    from studies import orderings

    monkeypatch.delenv(linalg.ORDERING_VARIABLE, raising=False)
    out = tmp_path / "o.json"
    assert orderings.main(["turek_hron", "--set", "case=CSM1", "--set", "order=2",
                           "--repeats", "2", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert [(r["ordering"], r["repeat"]) for r in doc["rows"]] == [
        ("minimum_degree", 1), ("metis", 1), ("minimum_degree", 2), ("metis", 2)]
    for r in doc["rows"]:
        assert r["new_s"] > 0 and r["refactor_s"] > 0 and r["solve_s"] > 0
    assert doc["factorised_dofs"] > 0 and doc["assembly_s"] > 0
    assert linalg.ORDERING_VARIABLE not in __import__("os").environ


def test_an_unknown_ordering_exits_2_naming_it(capsys):
    from studies import orderings

    assert orderings.main(["turek_hron", "--orderings", "metis,amd"]) == 2
    assert "'amd'" in capsys.readouterr().err
