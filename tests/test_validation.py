"""studies.validation: every paper's cases, their coarse --quick runs, resume, the report."""

import json

import numpy as np
import pytest

from studies import validation as v
from workbench.result import Result


def _strict(text: str):
    def no_constant(name):
        raise ValueError(f"not JSON: {name}")
    return json.loads(text, parse_constant=no_constant)


def test_every_row_names_a_case_of_its_scene_and_every_case_has_a_row():
    for scene, rows in v.ROWS.items():
        for row in rows:
            assert v.CASES[row.case].scene == scene, row.key
            assert all(v.CASES[n].scene == scene for n in row.rungs), row.key
            assert row.where and row.conditions
        named = {r.case for r in rows} | {n for r in rows for n in r.rungs}
        assert {c.name for c in v.CASES.values() if c.scene == scene} <= named


def test_case_commands_are_the_overrides_and_valid_parameters():
    from models import get_scene

    for case in v.CASES.values():
        scene = get_scene(case.scene)
        scene.make_config(case.params())  # the paper's conditions are valid parameters
        scene.make_config(case.params(quick=True))
        for k, val in case.sets.items():
            assert f"--set {k}={v._word(val)}" in case.command()


def test_cycle_amplitudes_and_last_cycle_change_on_a_known_series():
    t = np.linspace(0.0, 3.0, 601)
    amp = np.where(t < 1, 1.0, np.where(t < 2, 2.0, 2.1))
    res = Result(scene="robotic_fish", params={"frequency": 1.0},
                 series={"time": t, "tail_z": amp * np.sin(2 * np.pi * t)})
    a = v.cycle_amplitudes(res, 1.0)
    assert a == pytest.approx([1.0, 2.0, 2.1], rel=1e-3)
    assert v.last_cycle_change()(res, {}) == pytest.approx(0.1 / 2.1, rel=1e-3)


def test_the_marker_phase_wavelength_is_the_last_cycles_travelling_wave():
    from models import soft_eel as se

    c = se.Config()
    f, lam = c.frequency, 0.6 * c.body_length
    t = np.arange(0.0, 2.5 / f, 1.0 / (40 * f))
    # a wave of the body's length in the first cycle, of 0.6 of it from the second on
    series = {"time": t}
    for m in se.MARKERS:
        s = se.marker_points(c)[m][0] - se.marker_points(c)["A1"][0]
        k = np.where(t < 1.0 / f, 1.0 / c.body_length, 1.0 / lam)
        series[f"y_{m}"] = 0.01 * np.cos(2 * np.pi * (f * t - s * k))
    res = Result(scene="soft_eel", params={}, series=series)
    assert v.marker_phase_wavelength(res, {}) == pytest.approx(0.6, rel=1e-3)
    # the wave travelling tail to head: negative
    for m in se.MARKERS:
        series[f"y_{m}"] = series[f"y_{m}"][::-1]
    assert v.marker_phase_wavelength(res, {}) < 0
    # less than one cycle: nothing to fit
    short = Result(scene="soft_eel", params={},
                   series={k: np.asarray(x)[t < 0.9 / f] for k, x in series.items()})
    assert v.marker_phase_wavelength(short, {}) is None


def test_peak_time_rise_time_and_drive_lag_on_a_known_series():
    from models.robotic_fish import POSITIVE_DRIVE_SIDE

    f, lag = 3.0, np.radians(150.0)
    t = np.linspace(0.0, 2.0, 241)  # 40 samples per cycle, as the 3 Hz case
    w = 2 * np.pi * f
    res = Result(scene="robotic_fish", params={"frequency": f},
                 series={"time": t, "voltage_a": 500 + 1000 * np.sin(w * t),
                         "voltage_b": 500 - 1000 * np.sin(w * t),
                         "tail_z": POSITIVE_DRIVE_SIDE * 0.01 * np.sin(w * t - lag)})
    T = 1 / f
    assert v.drive_lag(res, {}) == pytest.approx(150.0, abs=0.5)
    # the peak a quarter period and the lag after the cycle start, found between samples
    assert v.peak_phase_time(res, {}) == pytest.approx(T / 4 + lag / w, abs=2e-4)
    assert v.rise_time(res, {}) == pytest.approx(T / 4, abs=5e-4)
    # a tail that follows the drive: no lag, the peak a quarter period into the cycle
    res.series["tail_z"] = POSITIVE_DRIVE_SIDE * 0.01 * np.sin(w * t)
    assert v.drive_lag(res, {}) == pytest.approx(0.0, abs=0.5) or \
        v.drive_lag(res, {}) == pytest.approx(360.0, abs=0.5)
    assert v.peak_phase_time(res, {}) == pytest.approx(T / 4, abs=2e-4)


def test_row_report_difference_and_goal():
    row = next(r for r in v.FISH_ROWS if r.key == "tail_1hz_sine_3d")
    rep = v.row_report(row, {"status": "succeeded", "measures": {row.key: 0.030,
                             f"{row.key}.last_cycle_change": 0.004}})
    assert rep["value"] == pytest.approx(30.0)
    assert rep["difference"] == pytest.approx((30.0 - 24.7) / 24.7)
    assert rep["meets_goal"] is False  # 21 % above the experiment
    rep = v.row_report(row, {"status": "succeeded", "measures": {row.key: 0.027}})
    assert rep["meets_goal"] is True
    assert v.row_report(row, None)["status"] == "not run"


def test_a_failed_run_gives_its_rows_no_value_but_keeps_their_evidence():
    row = next(r for r in v.PNEUNET_ROWS if r.key == "dP_ave_max_ramp01s_2d_laminar")
    rep = v.row_report(row, {"status": "failed", "measures": {
        row.key: 458.0, f"{row.key}.at_time_s": 0.002}})  # a maximum over 2.75 ms of 100
    assert rep["status"] == "failed" and rep["value"] is None and rep["difference"] is None
    assert rep["evidence"]["at_time_s"] == 0.002


def test_a_rung_reports_the_rows_measure_and_its_change():
    row = next(r for r in v.FISH_ROWS if r.key == "tail_1hz_sine_2d_hu_washizu")
    dt, mesh = row.rungs
    rep = v.row_report(row, {"status": "succeeded", "measures": {row.key: 0.030}},
                       {dt: {"status": "succeeded", "measures": {row.key: 0.0303}}})
    assert rep["rungs"][dt]["value"] == pytest.approx(30.3)
    assert rep["rungs"][dt]["change"] == pytest.approx(0.01)
    assert rep["rungs"][mesh] == {"status": "not run", "value": None, "change": None}
    md_cell = v._rung_cell(dt, rep["rungs"][dt], "mm")
    assert "30.3 mm" in md_cell and "+1.00 %" in md_cell
    # the rung's run measures the row's quantity although the row names another case
    t = np.linspace(0.0, 3.0, 601)
    res = Result(scene="robotic_fish", params={"frequency": 1.0},
                 series={"time": t, "tail_z": 0.02 * np.sin(2 * np.pi * t)},
                 quantities={"tail_amplitude": 0.02})
    assert v.measures_of(res, v.CASES[dt], {})[row.key] == pytest.approx(0.02)


def test_a_report_keeps_the_runs_of_cases_another_version_names():
    """A study process started before a case was added writes the store after the newer
    process that ran the case: the entry survives, and the report skips what it cannot
    describe."""
    entry = {"sets": {"variant": "chamber2d"}, "status": "succeeded", "measures": {}}
    store = {"cases": {"pneunet_case_of_a_newer_version": entry}}
    rep = v.scene_report("pneunet", store)
    assert rep["cases"]["pneunet_case_of_a_newer_version"] == entry
    assert rep["cases"]["pneunet_gravity_3d"] == {"status": "not run"}
    assert "pneunet_case_of_a_newer_version" not in v.markdown(
        {s: v.scene_report(s, store if s == "pneunet" else {}) for s in v.SCENES}, False)


def test_bad_arguments_exit_2_naming_them(capsys):
    assert v.main(["octopus"]) == 2
    assert "octopus" in capsys.readouterr().err
    assert v.main(["pneunet", "--cases", "fish_1hz_sine_3d"]) == 2
    assert "--cases" in capsys.readouterr().err
    assert v.main(["--threads", "0", "--list"]) == 2
    assert v.main(["robotic_fish", "--rerun", "pneunet_gravity_3d", "--list"]) == 2
    assert "--rerun" in capsys.readouterr().err


def test_quick_runs_every_case_writes_the_report_and_resumes(tmp_path, monkeypatch):
    rc = v.main(["--quick", "--out", str(tmp_path), "--threads", "2"])
    assert rc in (0, 3)
    md = (tmp_path / "validation.md").read_text()
    assert "they validate nothing" in md
    for scene, rows in v.ROWS.items():
        report = _strict((tmp_path / f"validation_{scene}.json").read_text())
        assert [r["key"] for r in report["rows"]] == [r.key for r in rows]
        for name, entry in report["cases"].items():
            assert entry["status"] in ("succeeded", "failed"), name
            if entry["status"] == "failed":  # a typed failure with where it happened
                assert entry["error"]["reason"] and entry["error"]["time"] is not None
            else:
                assert entry["ndof"] > 0 and entry["wall_time_s"] > 0
        for row in rows:
            assert f"| {row.label} |" in md
            assert f"`{row.case}`" in md
    fish = _strict((tmp_path / "validation_robotic_fish.json").read_text())
    assert fish["rows"][0]["value"] is not None  # the coarse sine run gives an amplitude
    pneunet = _strict((tmp_path / "validation_pneunet.json").read_text())
    assert pneunet["cases"]["pneunet_gravity_3d"]["status"] == "succeeded"
    # the quick versions of these two are the same run: run once, shared
    assert (pneunet["cases"]["pneunet_gravity_2d_chamber_sides_top"]["same_run_as"]
            == "pneunet_gravity_3d_sides_top")
    assert pneunet["rows"][1]["value"] < 0  # the tip sags

    def no_rerun(*args, **kwargs):
        raise AssertionError("a stored case was run again")

    monkeypatch.setattr(v, "run_case", no_rerun)
    assert v.main(["--quick", "--out", str(tmp_path)]) == 0
    (tmp_path / "validation.md").unlink()
    assert v.main(["--quick", "--out", str(tmp_path), "--report"]) == 0
    assert (tmp_path / "validation.md").read_text() == md
    again = _strict((tmp_path / "validation_robotic_fish.json").read_text())
    assert again["rows"] == fish["rows"]


def test_a_case_kept_as_a_stored_run_is_taken_from_it_not_run(tmp_path, monkeypatch):
    case = v.CASES["eel_self_propelled_09hz"]
    kept = tmp_path / "docs" / case.stored
    kept.parent.mkdir(parents=True)
    kept.write_text(json.dumps({"ndof": 100, "quantities": {
        "swim_speed": 0.0324, "wavelength_ratio": 1.0, "swim_speed_change": 0.001}}))

    def no_run(*args, **kwargs):
        raise AssertionError("a case with a stored run was run")

    monkeypatch.setattr(v, "run_case", no_run)
    reports, ok = v.validate(("soft_eel",), {case.name}, False, tmp_path / "out",
                             tmp_path / "docs")
    rows = {r["key"]: r for r in reports["soft_eel"]["rows"]}
    speed = rows["swim_speed_09hz"]
    assert speed["value"] == pytest.approx(32.4) and speed["meets_goal"] is True
    assert speed["evidence"]["slip_ratio"] == pytest.approx(0.0324 / (0.36 * 0.9))
    assert speed["evidence"]["speed_at_0.63_m_s"] == pytest.approx(0.63 * 0.0324)
    assert rows["wavelength_self_propelled"]["evidence"]["drive"] == pytest.approx(1.0)
    entry = reports["soft_eel"]["cases"][case.name]
    assert entry["status"] == "succeeded" and entry["stored_from"].endswith(case.stored)


def test_a_rerun_case_runs_again_and_its_old_run_is_kept(tmp_path, monkeypatch):
    case = v.CASES["eel_self_propelled_09hz"]  # stored, so otherwise never run
    kept = tmp_path / "docs" / case.stored
    kept.parent.mkdir(parents=True)
    kept.write_text(json.dumps({"ndof": 100, "quantities": {"swim_speed": 0.0324}}))
    old_run = tmp_path / "out" / "runs" / case.name
    old_run.mkdir(parents=True)
    (old_run / "checkpoint.h5").write_text("the run before the change")
    calls = []

    def run_case(c, quick, runs, threads_n, progress):
        calls.append(c.name)
        assert not (runs / c.name).exists()  # it starts afresh, not from the old checkpoint
        # the stored entry is gone while it runs: interrupted, the next call resumes it
        stored = json.loads((tmp_path / "docs" / "figures" / "validation_soft_eel.json")
                            .read_text())
        assert stored["cases"][c.name] == {"status": "not run"}
        return {"sets": c.params(quick), "status": "succeeded", "wall_time_s": 1.0,
                "ndof": 7, "quantities": {"swim_speed": 0.03}, "measures": {}, "error": None}

    monkeypatch.setattr(v, "run_case", run_case)
    v.validate(("soft_eel",), {case.name}, False, tmp_path / "out", tmp_path / "docs")
    reports, _ = v.validate(("soft_eel",), {case.name}, False, tmp_path / "out",
                            tmp_path / "docs", rerun=frozenset({case.name}))
    assert calls == [case.name]
    assert reports["soft_eel"]["cases"][case.name]["ndof"] == 7
    previous = old_run.with_name(case.name + ".previous") / "checkpoint.h5"
    assert previous.read_text() == "the run before the change"


def test_the_inflation_lead_is_how_much_earlier_the_last_chamber_inflates():
    t = np.linspace(0.0, 1.0, 101)
    res = Result(scene="pneunet", params={}, series={
        "time": t, "volume_01": 1.0 + np.clip(t - 0.2, 0, None),  # half at t = 0.6
        "volume_02": 1.0 + np.clip(2 * t, 0, 1.0)})  # half at t = 0.25
    assert v.inflation_lead(res, {}) == pytest.approx(0.35, abs=1e-9)
