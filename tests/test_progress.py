"""Progress bars: into a log file (stderr not a terminal) they redraw seldom."""

from workbench.progress import TimeBar


def test_time_bar_into_a_log_redraws_seldom_and_closes_once(capsys, monkeypatch):
    monkeypatch.delenv("TQDM_MININTERVAL", raising=False)
    bar = TimeBar()
    for i in range(1, 201):
        bar(i * 0.005, 1.0)
    bar.close()
    bar.close()  # a second close (error path, then finally) draws nothing more
    err = capsys.readouterr().err
    draws = err.count("\r")
    assert 1 <= draws <= 3, err  # the first draw and the final one, not one per step
    assert "1/1 s" in err.splitlines()[-1]


def test_time_bar_redraw_interval_from_the_environment(capsys, monkeypatch):
    monkeypatch.setenv("TQDM_MININTERVAL", "0")
    bar = TimeBar()
    for i in range(1, 51):
        bar(i * 0.02, 1.0)
    bar.close()
    assert capsys.readouterr().err.count("\r") > 10  # redrawn as it goes
