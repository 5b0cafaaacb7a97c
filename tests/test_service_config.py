"""``python -m service`` flags and environment variables."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from service_fixtures import start_service  # noqa: F401

from service.config import Settings, is_loopback, parse

REPO = Path(__file__).resolve().parents[1]


def test_defaults():
    s = parse([], env={})
    assert (s.host, s.port, s.workers, s.executor, s.scheduler, s.token) == (
        "127.0.0.1", 8000, 2, "local", None, None)
    assert s == Settings()


def test_environment_and_flags():
    env = {"FSI_HOST": "0.0.0.0", "FSI_PORT": "9000", "FSI_DATA_DIR": "/tmp/x",
           "FSI_WORKERS": "3", "FSI_TOKEN": "t", "FSI_EXECUTOR": "dask",
           "FSI_SCHEDULER": "tcp://10.0.0.1:8786", "FSI_MAX_SWEEP_JOBS": "20"}
    s = parse([], env=env)
    assert (s.host, s.port, s.data_dir, s.workers, s.token, s.executor, s.scheduler,
            s.max_sweep_jobs) == ("0.0.0.0", 9000, Path("/tmp/x"), 3, "t", "dask",
                                  "tcp://10.0.0.1:8786", 20)
    s = parse(["--workers", "1", "--port", "8123"], env=env)  # flags win
    assert (s.workers, s.port) == (1, 8123)


@pytest.mark.parametrize("argv, env, message", [
    (["--workers", "-1"], {}, "--workers"),
    (["--workers", "two"], {}, "--workers"),
    ([], {"FSI_WORKERS": "x"}, "FSI_WORKERS"),
    (["--port", "70000"], {}, "--port"),
    (["--executor", "slurm"], {}, "one of local, dask"),
    (["--executor", "dask"], {}, "--scheduler"),
    (["--scheduler", "tcp://h:1"], {}, "--executor dask"),
    (["--host", "0.0.0.0"], {}, "token"),
    (["--host", "192.168.1.5"], {}, "token"),
    (["--bogus"], {}, "unrecognized"),
])
def test_bad_flags_exit_2(argv, env, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        parse(argv, env=env)
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err


def test_loopback():
    assert all(map(is_loopback, ["127.0.0.1", "127.0.0.2", "::1", "localhost"]))
    assert not any(map(is_loopback, ["0.0.0.0", "::", "10.1.2.3", "example.org"]))
    assert parse(["--host", "0.0.0.0", "--token", "t"], env={}).host == "0.0.0.0"


def test_command_line_exit_code_and_message():
    run = subprocess.run([sys.executable, "-m", "service", "--host", "0.0.0.0"], cwd=REPO,
                         capture_output=True, text=True, timeout=60,
                         env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(REPO)})
    assert run.returncode == 2
    assert "requires" not in run.stdout and "API token is required" in run.stderr


def test_second_service_on_same_data_dir_is_refused(start_service):  # noqa: F811
    svc = start_service(workers=0)
    run = subprocess.run([sys.executable, "-m", "service", "--data-dir", str(svc.data_dir),
                          "--port", "0"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "in use by another service" in run.stderr
