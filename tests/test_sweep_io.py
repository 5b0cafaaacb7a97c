"""The sweep studies' shared path: a real sweep through the embedded service, its files."""

import json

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
