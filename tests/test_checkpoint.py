"""Checkpoints and resumed runs: a run stopped after a step and resumed from its
checkpoint in a fresh solver ends where the uninterrupted run ends (real solves)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from models import get_scene
from workbench.checkpoint import Checkpoint
from workbench.errors import InputError
from workbench.runner import RunContext

#: The 2D chamber with the air, gravity first, then five pressure steps (seconds).
CHAMBER = {"variant": "chamber2d", "model": "fsi", "order": 2, "h": 0.001, "h_air": 0.002,
           "ramp_time": 0.5, "steps": 5}


def _stop_after(t_stop):
    def progress(t, t_end):
        if t >= t_stop - 1e-12:
            raise KeyboardInterrupt
    return progress


def test_a_resumed_run_ends_where_the_uninterrupted_one_ends(tmp_path):
    scene = get_scene("pneunet")
    config = scene.make_config(CHAMBER)
    whole = scene.run(config)
    ck = tmp_path / "run.ckpt.h5"
    with pytest.raises(KeyboardInterrupt) as stopped:
        RunContext.checkpointed(ck, every_s=0.0).run(scene, config, _stop_after(0.2))
    assert stopped.value.result.status == "interrupted"
    saved = Checkpoint.read(ck)
    assert saved.step == 2 and saved.time == pytest.approx(0.2)
    assert len(saved.rows["time"]) == 3  # the initial state and two steps
    resumed = RunContext.checkpointed(ck, every_s=0.0, resume=ck).run(scene, config)
    assert resumed.status == "succeeded"
    np.testing.assert_array_equal(resumed.series["time"], whole.series["time"])
    travel = np.max(np.abs(whole.series["tip_dy"]))
    for key in ("tip_dx", "tip_dy", "wall_outward"):
        # the resumed solver starts with a fresh Jacobian: the same states to the Newton
        # tolerance, not bit for bit
        assert np.max(np.abs(resumed.series[key] - whole.series[key])) < 1e-6 * max(travel, 1e-3)
    scale = np.max(np.abs(whole.series["dP_ave"]))
    assert np.max(np.abs(resumed.series["dP_ave"] - whole.series["dP_ave"])) < 1e-4 * scale
    assert resumed.quantities["tip_dy_gravity"] == whole.quantities["tip_dy_gravity"]
    meta = resumed.metadata
    assert meta["steps"] == 5 and meta["resumed"]["step"] == 2
    assert len(meta["wall_time_segments_s"]) == 2
    assert meta["wall_time_s"] == pytest.approx(sum(meta["wall_time_segments_s"]))
    assert Checkpoint.read(ck).step == 5  # the last step is always written


def test_a_checkpoint_of_other_parameters_is_refused(tmp_path):
    scene = get_scene("pneunet")
    ck = tmp_path / "run.ckpt.h5"
    with pytest.raises(KeyboardInterrupt):
        scene.run(scene.make_config(CHAMBER), progress=_stop_after(0.1),
                  context=RunContext.checkpointed(ck))
    other = scene.make_config({**CHAMBER, "ramp_time": 1.0})
    with pytest.raises(InputError) as err:
        scene.run(other, context=RunContext.checkpointed(resume=ck))
    assert err.value.param == "ramp_time" and "0.5" in str(err.value)
    # the output choices are not the run's: a resumed run may write VTK where it did not
    with_vtk = scene.make_config({**CHAMBER, "vtk": True, "vtk_every": 2})
    resumed = scene.run(with_vtk, out_dir=tmp_path / "out",
                        context=RunContext.checkpointed(resume=ck))
    assert resumed.status == "succeeded" and resumed.params["vtk"] is True
    assert list((tmp_path / "out").rglob("*.vtu"))


def _drop_param(path, name):
    """Make ``path`` look written before the scene had parameter ``name``."""
    import h5py

    with h5py.File(path, "r+") as f:
        params = json.loads(f.attrs["params"])
        del params[name]
        f.attrs["params"] = json.dumps(params)


def test_a_checkpoint_older_than_a_parameter_resumes_at_its_default(tmp_path, caplog):
    scene = get_scene("pneunet")
    ck = tmp_path / "run.ckpt.h5"
    with pytest.raises(KeyboardInterrupt):
        scene.run(scene.make_config(CHAMBER), progress=_stop_after(0.1),
                  context=RunContext.checkpointed(ck, every_s=0.0))
    _drop_param(ck, "newton_state_rtol")
    resumed = scene.run(scene.make_config(CHAMBER), context=RunContext.checkpointed(resume=ck))
    assert resumed.metadata["resumed"]["step"] == 1
    # at another value it is another run: refused on the command line, and in a queue
    # started afresh with the refused checkpoint kept beside the new one
    other = scene.make_config({**CHAMBER, "newton_state_rtol": 1e-3})
    with pytest.raises(InputError) as err:
        scene.run(other, context=RunContext.checkpointed(resume=ck))
    assert err.value.param == "newton_state_rtol"
    with caplog.at_level("WARNING", logger="workbench.checkpoint"):
        fresh = scene.run(other, context=RunContext.checkpointed(ck, resume=ck, strict=False))
    assert "resumed" not in fresh.metadata and fresh.status == "succeeded"
    kept = tmp_path / "run.ckpt.refused.h5"
    assert Checkpoint.read(kept).step == 1 and Checkpoint.read(ck).step == 5
    assert "newton_state_rtol" in caplog.text and str(kept) in caplog.text


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "workbench", *args], capture_output=True,
                          text=True, timeout=300)


def test_the_cli_resumes_with_the_checkpoints_parameters(tmp_path):
    ck = str(tmp_path / "run.ckpt.h5")
    sets = [a for k, v in CHAMBER.items() for a in ("--set", f"{k}={v}")]
    first = _cli("run", "pneunet", *sets, "--checkpoint", ck, "--checkpoint-every", "0",
                 "--json", "--quiet")
    assert first.returncode == 0, first.stderr
    # resuming after the last step: nothing left to do, the same result
    again = _cli("run", "pneunet", "--resume", ck, "--json", "--quiet")
    assert again.returncode == 0, again.stderr
    a, b = json.loads(first.stdout), json.loads(again.stdout)
    assert b["params"] == a["params"]
    assert b["quantities"]["tip_dy"] == a["quantities"]["tip_dy"]


@pytest.mark.parametrize("args,param", [
    (("run", "pneunet", "--resume", "no-such-file.h5"), "--resume"),
    (("run", "turek_hron", "--set", "case=CSM1", "--checkpoint", "x.h5"), "--checkpoint"),
    (("run", "pneunet", "--checkpoint", "x.h5", "--checkpoint-every", "-1"),
     "--checkpoint-every"),
])
def test_bad_checkpoint_arguments_exit_2_naming_them(tmp_path, args, param):
    out = subprocess.run([sys.executable, "-m", "workbench", *args, "--json"],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert f"'{param}'" in out.stderr
