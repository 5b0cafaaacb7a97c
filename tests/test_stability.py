"""The stability catalogue's classification, on its cases that run in seconds."""

from studies.stability import Case, catalogue, run_case


def test_rejected_input_never_starts_a_solve(tmp_path):
    case = Case("bad", "turek_hron", {"case": "CSM1", "nu_s": 0.5}, "nu = 0.5")
    row = run_case(case, tmp_path)
    assert row["outcome"] == "rejected" and "'nu_s'" in row["detail"]
    assert not (tmp_path / "bad").exists()  # nothing was written, nothing was run


def test_newton_failure_is_classified_with_its_reason(tmp_path):
    case = Case("maxit", "turek_hron",
                {"case": "CSM1", "order": 2, "newton_max_iterations": 1}, "one iteration")
    row = run_case(case, tmp_path)
    assert row["outcome"] == "failed" and row["reason"] == "newton_divergence"
    assert row["residuals"] and (tmp_path / "maxit" / "result.h5").exists()


def test_stiff_solid_converges_and_reports_its_solver_statistics(tmp_path):
    case = Case("stiff", "turek_hron", {"case": "CSM1", "order": 2, "nu_s": 0.4999}, "locking")
    row = run_case(case, tmp_path)
    assert row["outcome"] in ("converged", "adapted")
    assert row["newton_per_step"] >= 1 and row["ndof"] > 0


def test_catalogue_covers_the_required_families():
    names = [c.name for c in catalogue()]
    for family in ("added_mass", "dt_large", "dt_tiny", "incompressible", "large_deformation",
                   "high_re", "rejected"):
        assert any(n.startswith(family) for n in names), family


def test_newton_failure_reports_a_collapsing_mesh_map():
    from workbench.errors import NewtonDivergence
    from workbench.timestepping import _note_collapsing_mesh

    where = (0.3785, -0.0001)
    err = NewtonDivergence("no acceptable step", time=0.245, step=49, residuals=[3e3, 1e3])
    _note_collapsing_mesh(err, [(j, where) for j in (0.55, 0.42, 0.28, 0.14)])
    assert "collapsing" in str(err) and "0.14" in str(err)
    assert err.details["mesh_det_F_recent"] == [0.55, 0.42, 0.28, 0.14]
    steady = NewtonDivergence("no acceptable step", time=1.0, step=9)
    _note_collapsing_mesh(steady, [(j, where) for j in (0.9, 0.91, 0.9)])
    assert "collapsing" not in str(steady) and "mesh_det_F_recent" in steady.details


def test_energy_ratio_is_one_for_a_resolved_oscillation_sampled_coarsely():
    import numpy as np

    from studies.stability import energy_ratio

    def series(steps_per_period, growth=0.0):
        t = np.linspace(0.0, 4.0, 4 * steps_per_period + 1)
        return {"time": t, "kinetic_energy": np.exp(growth * t) * np.sin(2 * np.pi * t) ** 2}

    fine = series(80)
    assert abs(energy_ratio(series(4), fine) - 1.0) < 1e-9  # the maximum would read 0 or 1
    assert energy_ratio(series(4, growth=0.5), fine) > 2.0  # energy put in by the scheme
    assert energy_ratio(series(80, growth=-0.5), fine) < 0.5  # damped away
    assert energy_ratio({"time": fine["time"]}, fine) is None  # no energies recorded


def test_energy_plot_draws_each_case_against_its_reference(tmp_path):
    import numpy as np

    from studies.stability import _energy_against_references, plot_energy

    t = np.linspace(0.0, 1.0, 21)
    rows = [{"case": name, "_series": {"time": t, "kinetic_energy": (1 + g * t) * t}}
            for name, g in (("dt_reference", 0.0), ("dt_large_implicit_euler", -0.5))]
    _energy_against_references(rows)
    assert rows[1]["energy_against"] == "dt_reference" and rows[1]["energy_ratio"] < 1
    assert plot_energy(rows, tmp_path / "e.png") and (tmp_path / "e.png").stat().st_size > 0
    assert not plot_energy([{"case": "dt_reference"}], tmp_path / "none.png")


def test_energy_ratio_compares_the_same_window_whatever_the_sampling():
    import numpy as np

    from studies.stability import energy_ratio

    # a start from rest, energy growing as t^4: ten steps against a hundred, with the
    # window's start between samples of the coarse one (round-off in t)
    coarse = np.concatenate(([0.0], np.cumsum([1e-6] * 10)))  # t_5 = 4.9999999999999996e-06
    fine = np.linspace(0.0, 1e-5, 101)
    ratio = energy_ratio({"time": coarse, "kinetic_energy": coarse**4},
                         {"time": fine, "kinetic_energy": fine**4})
    assert abs(ratio - 1.0) < 0.02  # the trapezoidal error of the coarse samples alone
