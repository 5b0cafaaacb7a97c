"""The error-against-run-time helper: orders, Pareto fronts and a real ladder."""

import math

import pytest

from models import SCENES
from workbench.ladder import Rung, analyse, observed_order, pareto_front, run_ladder


def test_observed_order_of_a_second_order_sequence():
    q = [1.0 + 0.3 * h**2 for h in (0.4, 0.2, 0.1)]
    assert observed_order(q) == pytest.approx(2.0)
    assert observed_order([1.0, 1.0, 1.0]) is None  # no change, no order


def test_pareto_front_keeps_only_undominated_rungs():
    pts = [("a", 1.0, 1e-2), ("b", 2.0, 1e-3), ("c", 3.0, 5e-3), ("d", 4.0, 1e-4)]
    assert pareto_front(pts) == ["a", "b", "d"]


def test_csm1_ladder_converges_towards_the_reference():
    scene = SCENES["turek_hron"]
    rungs = run_ladder(scene, {"case": "CSM1"},
                       [("k2", {"order": 2}), ("k3", {"order": 3}), ("k4", {"order": 4})])
    ref = {"ux_A": -7.18767e-3, "uy_A": -66.1023e-3}
    a = analyse(rungs, ("ux_A", "uy_A"), ref)
    assert all(r.status == "succeeded" and r.wall_time_s > 0 for r in rungs)
    assert rungs[2].ndof > rungs[1].ndof > rungs[0].ndof
    for q in ("ux_A", "uy_A"):
        assert rungs[-1].errors[q] < rungs[0].errors[q] and rungs[-1].errors[q] < 1e-3
        assert a.pareto[q]
    # without a reference the finest rung is the reference and has zero error
    b = analyse(rungs, ("uy_A",))
    assert b.against.startswith("finest") and rungs[-1].errors["uy_A"] == 0.0
    assert math.isfinite(rungs[0].errors["uy_A"])


def test_of_equally_many_unknowns_the_last_listed_rung_is_the_finest():
    # time-step rungs on one mesh: the same ndof, listed coarse to fine
    rungs = [Rung("s40", {}, {"q": 1.0}, 1.0, 100, "succeeded"),
             Rung("s80", {}, {"q": 1.5}, 2.0, 100, "succeeded"),
             Rung("s160", {}, {"q": 2.0}, 4.0, 100, "succeeded"),
             Rung("s320", {}, {"q": 9.0}, 8.0, 100, "failed")]
    a = analyse(rungs, ("q",))
    assert a.against == "finest rung (s160)"
    assert rungs[2].errors["q"] == 0.0 and rungs[0].errors["q"] == 0.5


def test_the_plot_leaves_the_backend_as_it_is(tmp_path):
    """A notebook's backend stays: the plot is drawn on a Figure of its own."""
    import matplotlib

    from workbench.ladder import Analysis, plot

    rungs = [Rung("k2", {}, wall_time_s=1.0, status="succeeded", errors={"q": 1e-2}),
             Rung("k3", {}, wall_time_s=2.0, status="succeeded", errors={"q": 1e-3})]
    before = matplotlib.get_backend()
    matplotlib.use("svg")
    try:
        plot(Analysis("reference", rungs, {"q": 3.3}, {"q": ["k2", "k3"]}), ["q"],
             tmp_path / "p.png", title="test")
        assert matplotlib.get_backend() == "svg"
    finally:
        matplotlib.use(before)
    assert (tmp_path / "p.png").stat().st_size > 1000


def test_tolerance_rungs_take_a_mesh_rungs_values_loosest_first():
    from workbench.errors import InputError
    from workbench.ladder import LadderSpec, tolerance_rungs

    spec = LadderSpec(base={"dim": 2}, rungs=(("h4", {"body_h": 0.004}), ("h2", {"body_h": 0.002})),
                      quantities=("q",))
    assert tolerance_rungs(spec, [1e-3, 1e-2]) == (
        ("tol0.01", {"body_h": 0.004, "time_tolerance": 0.01}),
        ("tol0.001", {"body_h": 0.004, "time_tolerance": 0.001}))
    assert tolerance_rungs(spec, [1e-3], on="h2")[0][1]["body_h"] == 0.002
    with pytest.raises(InputError, match="'h8'.*h4, h2"):
        tolerance_rungs(spec, [1e-3], on="h8")
    with pytest.raises(InputError, match="-0.1.*'--tolerances'"):
        tolerance_rungs(spec, [-0.1])


def test_each_tolerance_is_compared_with_the_next_tighter_one():
    from workbench.ladder import tolerance_changes

    rungs = [Rung("h4", {}, {"q": 1.0}, 1.0, 100, "succeeded"),
             Rung("tol0.01", {"time_tolerance": 1e-2}, {"q": 1.10}, 2.0, 100, "succeeded"),
             Rung("tol0.001", {"time_tolerance": 1e-3}, {"q": 1.0}, 5.0, 100, "succeeded"),
             Rung("tol0.0001", {"time_tolerance": 1e-4}, {}, 9.0, 100, "failed")]
    rows = tolerance_changes(rungs, ("q",))
    assert [r["label"] for r in rows] == ["tol0.01", "tol0.001", "tol0.0001"]
    assert rows[0]["tighter"] == "tol0.001" and rows[0]["tighter_wall_time_s"] == 5.0
    assert rows[0]["change"]["q"] == pytest.approx(0.10)
    assert rows[1]["change"]["q"] is None  # the tighter rung failed: nothing to compare
    assert rows[2]["tighter"] is None and rows[2]["change"] == {}
