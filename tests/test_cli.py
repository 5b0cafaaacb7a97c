"""The command line as users and the service call it: real processes, real solves."""

import json
import subprocess
import sys

import pytest


def cli(*args):
    return subprocess.run([sys.executable, "-m", "workbench", *args], capture_output=True,
                          text=True, timeout=300)


def test_scenes_and_show():
    out = cli("scenes")
    assert out.returncode == 0 and "turek_hron" in out.stdout
    show = cli("show", "turek_hron", "--json")
    assert show.returncode == 0
    params = {p["name"]: p for p in json.loads(show.stdout)["parameters"]}
    assert params["case"]["default"] == "FSI1" and "FSI3" in params["case"]["choices"]
    assert params["dt"]["unit"] == "s" and params["order"]["max"] == 6


def test_run_json_is_exactly_one_object():
    out = cli("run", "turek_hron", "--set", "case=CSM1", "--set", "order=2", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)  # the whole of stdout is one JSON object
    assert set(doc) == {"scene", "params", "quantities", "wall_time_s", "ndof", "status"}
    assert doc["status"] == "succeeded" and doc["params"]["case"] == "CSM1"
    assert set(doc["quantities"]) == {"ux_A", "uy_A"}
    assert abs(doc["quantities"]["uy_A"] / -66.1023e-3 - 1) < 0.01


@pytest.mark.parametrize("setting,name", [
    ("case=FSI9", "case"), ("order=1", "order"), ("dt=-0.001", "dt"), ("colour=blue", "colour"),
    ("order", "--set"),
])
def test_bad_input_exits_2_naming_the_parameter(setting, name):
    out = cli("run", "turek_hron", "--set", setting, "--json")
    assert out.returncode == 2
    assert out.stdout == ""  # nothing was run
    msg = out.stderr.strip()
    assert len(msg.splitlines()) == 1 and f"'{name}'" in msg and "allowed" in msg
    assert setting.partition("=")[2] in msg


def test_unknown_scene_exits_2():
    out = cli("run", "no_such_scene")
    assert out.returncode == 2 and "'scene'" in out.stderr


def test_numerical_failure_exits_3_with_the_reason_in_json():
    out = cli("run", "turek_hron", "--set", "case=CSM1", "--set", "order=2",
              "--set", "newton_max_iterations=1", "--json")
    assert out.returncode == 3
    doc = json.loads(out.stdout)
    assert doc["status"] == "failed" and doc["error"]["reason"] == "newton_divergence"
    assert len(doc["error"]["residuals"]) >= 2
