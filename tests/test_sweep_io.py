"""The sweep studies' shared path: a real sweep through the embedded service, its files."""

import json

import pytest

from studies.sweep_io import run_through_service, write_table
from workbench.result import Result


def test_sweep_through_the_embedded_service_downloads_results_and_writes_the_table(tmp_path):
    rows = run_through_service("turek_hron", {"nu_s": [0.3, 0.4]},
                               {"case": "CSM1", "order": 2}, 1,
                               lambda row: tmp_path / f"nu{row['nu_s']:g}.h5")
    assert sorted(r["nu_s"] for r in rows) == [0.3, 0.4]
    assert all(r["status"] == "succeeded" for r in rows)
    tips = {}
    for nu in (0.3, 0.4):
        res = Result.from_hdf5(tmp_path / f"nu{nu:g}.h5")
        assert res.params["nu_s"] == nu
        tips[nu] = res.quantities["uy_A"]
    assert tips[0.3] < 0 and tips[0.4] < 0 and tips[0.3] != tips[0.4]
    write_table(rows, tmp_path)
    assert json.loads((tmp_path / "table.json").read_text())[0].keys() == rows[0].keys()
    header = (tmp_path / "table.csv").read_text().splitlines()[0].split(",")
    assert "nu_s" in header and "status" in header


def test_the_coarse_fish_sweep_rejects_bad_input_before_any_run(tmp_path, capsys):
    from studies import fish_frequency_sweep as sweep

    code = sweep.main(["--coarse", "--set", "cycles=0.5", "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert "cycles" in err and "0.5" in err
    assert not (tmp_path / "table.csv").exists()


def test_pressurisation_verdict_needs_both_runs_at_the_peak(tmp_path):
    """A run that stopped before the peak pressure leaves no verdict (its partial
    trajectory covers only the start of the ramp); complete runs get one."""
    import numpy as np

    from studies.pneunet_pressurisation_rate import run_name, verdict

    t = np.linspace(0.0, 1.0, 11)
    fem = {"time": t, "inlet_pressure": 5e4 * t, "tip_dx": -0.1 * t, "tip_dy": 0.0 * t,
           "dP_first": 0.0 * t, "dP_last": 0.0 * t}
    close = {**fem, "tip_dx": -0.1 * t - 2e-4 * t, "dP_first": 1.0 + t, "dP_last": 2.0 + t}
    stopped = {k: v[:3] for k, v in close.items()}
    for ramp, fsi in ((1.0, close), (0.5, stopped)):
        for model, series in (("fsi", fsi), ("fem", fem)):
            Result(scene="pneunet", params={}, series=series).to_hdf5(
                tmp_path / "runs" / f"{run_name(model, ramp)}.h5")
    full, partial = verdict([], tmp_path, [1.0, 0.5], tolerance=0.01)
    assert full["fem_good_enough"] is True and full["tip_difference_rel"] == pytest.approx(2e-3)
    assert full["tip_difference_at_end"] == pytest.approx(2e-4)
    assert partial["fem_good_enough"] is None and partial["pressure_reached"] == 1e4
    written = json.loads((tmp_path / "verdict.json").read_text())["rates"]
    assert written[1]["fem_good_enough"] is None


def test_number_lists_take_positive_numbers_and_name_the_option():
    from workbench.cli import parse_numbers
    from workbench.errors import InputError

    assert parse_numbers("1, 2.5,,10", "--frequencies") == [1.0, 2.5, 10.0]
    assert parse_numbers("", "--depths") == []
    for bad in ("1,x", "0.5,-1", "0", "nan", "1,inf"):
        with pytest.raises(InputError) as err:
            parse_numbers(bad, "--rates")
        assert "--rates" in str(err.value) and bad in str(err.value)


@pytest.mark.parametrize("study, args, names", [
    ("fish_frequency_sweep", ["--frequencies", "2,five"], "--frequencies"),
    ("fish_frequency_sweep", ["--set", "cycles"], "--set"),
    ("pneunet_pressurisation_rate", ["--rates", "0.1,-1"], "--rates"),
    ("pneunet_pressurisation_rate", ["--set", "=3"], "--set"),
    ("eel_sweep", ["--depths", "0.02,deep"], "--depths"),
    ("eel_sweep", ["--set", "frequency"], "--set"),
    ("bench", ["turek_hron", "--set", "order"], "--set"),
    ("accuracy", ["turek_hron", "--set", "level"], "--set"),
])
def test_the_studies_refuse_bad_lists_and_settings_before_any_run(tmp_path, capsys, study,
                                                                  args, names):
    import importlib

    module = importlib.import_module(f"studies.{study}")
    out = ["--out", str(tmp_path / "out")] if study not in ("bench", "accuracy") else []
    assert module.main([*args, *out]) == 2
    assert f"'{names}'" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
