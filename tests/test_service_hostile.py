"""The service against a hostile but fair client: real uvicorn, real HTTP, real SQLite.

Every request is answered 2xx or a 4xx that names the place and what is
allowed; no request costs more than its limits; tokenless loopback refuses
foreign hosts and origins; acknowledged writes are flushed.
"""

from __future__ import annotations

import json
import os
import re
import socket
import sqlite3
import stat
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from service_fixtures import STEADY, http, queue_only, start_service, wait_job  # noqa: F401

from service.config import parse
from service.store import Store

JSON = {"content-type": "application/json"}


@pytest.fixture(scope="module")
def api(queue_only):  # noqa: F811
    with http(queue_only) as client:
        yield client


def post_raw(api: httpx.Client, path: str, body: bytes | str, **headers) -> httpx.Response:
    if isinstance(body, str):
        body = body.encode("utf-8", "surrogatepass")
    return api.post(path, content=body, headers={**JSON, **headers})


def detail_of(answer: httpx.Response, status: int = 422) -> list[dict]:
    """The answer's ``detail`` list, after checking its status and that it is strict JSON."""
    assert answer.status_code == status, answer.text[:500]
    text = answer.content.decode("utf-8")  # valid UTF-8: no lone surrogate got out
    body = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in an answer"))
    return body["detail"]


def queued(api) -> int:
    return api.get("/healthz").json()["jobs"]["queued"]


# -- 1. every request answered with 2xx or a 4xx naming the place -------------------------

NON_FINITE = ["NaN", "Infinity", "-Infinity", "1e309", "-1e309"]


@pytest.mark.parametrize("number", NON_FINITE)
@pytest.mark.parametrize("template, loc", [
    ('{"scene": "turek_hron", "params": {"dt": %s}}', ["body", "params", "dt"]),
    ('{"scene": "turek_hron", "params": {"order": %s}}', ["body", "params", "order"]),
    ('{"scene": %s, "params": {}}', ["body", "scene"]),
])
def test_non_finite_numbers_in_a_job_are_422(api, number, template, loc):
    before = queued(api)
    entry = detail_of(post_raw(api, "/jobs", template % number))[0]
    assert entry["loc"] == loc
    assert entry["msg"] and entry["value"] in ("nan", "inf", "-inf")
    assert queued(api) == before


@pytest.mark.parametrize("number", NON_FINITE)
@pytest.mark.parametrize("template, loc", [
    ('{"scene": "turek_hron", "base": {"theta_shift": %s}, "vary": {"order": [2]}}',
     ["body", "base", "theta_shift"]),
    ('{"scene": "turek_hron", "vary": {"dt": [0.01, %s]}}', ["body", "vary", "dt", 1]),
    # a base value that vary shadows is checked like any other
    ('{"scene": "turek_hron", "base": {"order": %s}, "vary": {"order": [2]}}',
     ["body", "base", "order"]),
])
def test_non_finite_numbers_in_a_sweep_are_422(api, number, template, loc):
    before = (queued(api), len(api.get("/sweeps").json()))
    entry = detail_of(post_raw(api, "/sweeps", template % number))[0]
    assert entry["loc"] == loc and "finite" in entry["msg"]
    assert (queued(api), len(api.get("/sweeps").json())) == before


def test_integer_beyond_float_range_is_422(api):
    entry = detail_of(api.post("/jobs", json={"scene": "turek_hron",
                                              "params": {"dt": 10**400}}))[0]
    assert entry["loc"] == ["body", "params", "dt"]
    assert entry["allowed"].startswith("a number >= 0.0")
    assert len(entry["value"]) < 100
    entry = detail_of(api.post("/jobs", json={"scene": "turek_hron",
                                              "params": {"order": -10**400}}))[0]
    assert entry["param"] == "order" and "integer" in entry["allowed"]
    # more digits than Python reads: the body itself is refused, naming what is allowed
    body = '{"scene": "turek_hron", "params": {"order": %s}}' % ("9" * 5000)
    entry = detail_of(post_raw(api, "/jobs", body))[0]
    assert entry["loc"] == ["body"] and "4300 digits" in entry["msg"]
    entry = detail_of(post_raw(api, "/jobs", "[" * 100_000))[0]
    assert entry["loc"] == ["body"] and "nesting" in entry["msg"]


def test_sweep_with_a_job_count_of_thousands_of_digits_is_422(api):
    vary = {f"p{i}": [1, 2] for i in range(15_000)}  # 2**15000 jobs: 4516 digits
    entry = detail_of(api.post("/sweeps", json={"scene": "turek_hron", "vary": vary}))[0]
    assert entry["loc"] == ["body", "vary"] and "too large" in entry["msg"]
    assert entry["allowed"] == "at most 1000 jobs"
    vary = {"order": [2, 3], "level": list(range(1000)), "dt": [0.1] * 1000}
    entry = detail_of(api.post("/sweeps", json={"scene": "turek_hron", "vary": vary}))[0]
    assert "2000000 jobs" in entry["msg"] and entry["value"] == 2_000_000


@pytest.mark.parametrize("path, body, loc", [
    ("/jobs", '{"scene": "\\ud800", "params": {}}', ["body", "scene"]),
    ("/jobs", '{"scene": "turek_hron", "params": {"case": "CSM1\\udfff"}}',
     ["body", "params", "case"]),
    ("/jobs", '{"scene": "turek_hron", "params": {"\\udc00": 1}}', None),
    ("/sweeps", '{"scene": "turek_hron", "vary": {"case": ["CSM1", "\\ud83d"]}}',
     ["body", "vary", "case", 1]),
    ("/sweeps", '{"scene": "turek_hron", "base": {"case": "\\ud800"}, "vary": {"case": ["CSM1"]}}',
     ["body", "base", "case"]),
])
def test_lone_surrogates_are_422(api, path, body, loc):
    entry = detail_of(post_raw(api, path, body))[0]
    assert "surrogate" in entry["msg"]
    if loc is not None:
        assert entry["loc"] == loc
    assert "\\ud" in json.dumps(entry["value"]) or "\\\\ud" in json.dumps(entry["value"])


def test_a_surrogate_pair_is_a_character(api):
    entry = detail_of(post_raw(api, "/jobs", '{"scene": "turek_hron", "params": '
                                             '{"case": "\\ud83d\\ude00"}}'))[0]
    assert entry["loc"] == ["body", "params", "case"] and entry["value"] == "\U0001F600"


def test_shadowed_base_values_are_validated(api):
    bad = {"scene": "turek_hron", "base": {**STEADY, "order": 99}, "vary": {"order": [2]}}
    entry = detail_of(api.post("/sweeps", json=bad))[0]
    assert entry["loc"] == ["body", "base", "order"] and entry["value"] == 99
    bad["base"]["order"] = "2"  # strict JSON types here too
    assert detail_of(api.post("/sweeps", json=bad))[0]["loc"] == ["body", "base", "order"]
    good = {"scene": "turek_hron", "base": {**STEADY, "order": 3}, "vary": {"order": [2]}}
    created = api.post("/sweeps", json=good)
    assert created.status_code == 201
    sweep = api.get(f"/sweeps/{created.json()['id']}").json()
    assert sweep["base"]["order"] == 3
    assert api.get(f"/jobs/{sweep['job_ids'][0]}").json()["params"]["order"] == 2
    api.post(f"/sweeps/{sweep['id']}/cancel")


@pytest.mark.parametrize("params, param", [
    ({"order": "2"}, "order"), ({"order": 2.0}, "order"), ({"order": True}, "order"),
    ({"dt": "0.01"}, "dt"), ({"dt": False}, "dt"), ({"vtk": "true"}, "vtk"),
    ({"vtk": 1}, "vtk"), ({"case": 1}, "case"),
])
def test_strict_json_types_over_http(api, params, param):
    entry = detail_of(api.post("/jobs", json={"scene": "turek_hron", "params": params}))[0]
    assert entry["loc"] == ["body", "params", param] and entry["param"] == param
    assert entry["allowed"]


def test_the_command_line_keeps_parsing_strings():
    from models import get_scene

    scene = get_scene("turek_hron")
    cfg = scene.make_config({"order": "2", "dt": "0.01", "vtk": "yes", "level": 1.0})
    assert (cfg.order, cfg.dt, cfg.vtk, cfg.level) == (2, 0.01, True, 1)
    from workbench.errors import InputError

    with pytest.raises(InputError):
        scene.make_config({"order": "2"}, strict=True)
    assert scene.make_config({"dt": 1, "order": 2}, strict=True).dt == 1.0


def test_a_422_quotes_a_bad_value_short(api):
    huge = "x" * 600_000
    for answer in (api.post("/jobs", json={"scene": huge}),
                   api.post("/jobs", json={"scene": "turek_hron", "params": {"case": huge}}),
                   api.post("/jobs", json={"scene": "turek_hron", "params": {"case": [huge]}}),
                   api.post("/jobs", json={"scene": "turek_hron", "params": {huge: 1}}),
                   api.post("/sweeps", json={"scene": "turek_hron", "vary": {"order": huge}})):
        assert answer.status_code == 422
        assert len(answer.content) < 4000, answer.text[:300]


def poison(db: Path) -> str:
    """A sweep stored by an older version: NaN and a lone surrogate in its base."""
    sweep_id = "0" * 31 + "p"
    conn = sqlite3.connect(db, isolation_level=None)
    params = json.dumps({**STEADY, "order": 2})
    conn.execute("BEGIN IMMEDIATE")
    conn.execute("INSERT INTO sweeps (id, scene, base, vary, created_at) VALUES (?, ?, ?, ?, ?)",
                 (sweep_id, "turek_hron", '{"order": "\\ud800", "dt": NaN, "\\udc01": 1}',
                  '{"order": [2, NaN]}', time.time()))
    conn.execute("INSERT INTO jobs (id, sweep_id, idx, scene, params, varied, headline, state, "
                 "created_at, quantities) VALUES (?, ?, 0, 'turek_hron', ?, '{\"order\": 2}', "
                 "'[]', 'queued', ?, '{\"q\": Infinity}')",
                 (sweep_id + "j", sweep_id, params, time.time()))
    conn.execute("COMMIT")
    conn.close()
    return sweep_id


def test_a_poisoned_sweep_stays_readable_and_cancellable(start_service):  # noqa: F811
    svc = start_service(workers=0)
    sweep_id = poison(svc.data_dir / "service.sqlite3")
    with http(svc) as api:
        for _ in range(2):
            sweep = api.get(f"/sweeps/{sweep_id}")
            assert sweep.status_code == 200, sweep.text
            assert sweep.json()["base"] == {"order": "\\ud800", "dt": None, "\\udc01": 1}
            assert api.get(f"/sweeps/{sweep_id}/table").status_code == 200
            assert api.get(f"/sweeps/{sweep_id}/table", params={"format": "csv"}
                           ).status_code == 200
            assert sweep_id in [s["id"] for s in api.get("/sweeps").json()]
            assert api.get(f"/jobs/{sweep_id}j").json()["quantities"] == {"q": None}
            cancelled = api.post(f"/sweeps/{sweep_id}/cancel")
            assert cancelled.status_code == 200 and cancelled.json()["state"] == "cancelled"


def test_nan_never_reaches_the_database(api, queue_only):  # noqa: F811
    created = api.post("/sweeps", json={"scene": "turek_hron", "base": STEADY,
                                        "vary": {"theta_shift": [0.0, 1e300]}})
    assert created.status_code == 201
    api.post(f"/sweeps/{created.json()['id']}/cancel")
    conn = sqlite3.connect(queue_only.data_dir / "service.sqlite3")
    for table, columns in (("sweeps", ("base", "vary")),
                           ("jobs", ("params", "varied", "quantities", "error"))):
        for row in conn.execute(f"SELECT {', '.join(columns)} FROM {table}"):
            for text in row:
                if text is not None:
                    json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} stored"))
    conn.close()
    with pytest.raises(ValueError):
        from service.store import _json

        _json({"x": float("nan")})


def test_no_answer_is_a_server_error(api):
    """A burst of odd requests: none answered 5xx."""
    bodies = ['{}', '[]', '"x"', 'null', '{"scene": null}', '{"scene": "turek_hron", "params": '
              '{"order": {"$gt": 1}}}', '{"scene": "turek_hron", "params": 5}',
              '{"scene": "turek_hron", "vary": {"order": [[]]}}', '\xff\xfe', '{"a": 1e-400}',
              '{"scene": "turek_hron", "base": {"order": 2}, "vary": {"order": [3], "": [1]}}']
    for path in ("/jobs", "/sweeps"):
        for body in bodies:
            answer = post_raw(api, path, body.encode("latin-1"))
            assert 400 <= answer.status_code < 500, (path, body, answer.text)
    for path in ("/jobs?limit=0", "/jobs?limit=99999999999999999999999", "/jobs?cursor=-1",
                 "/sweeps?cursor=" + "9" * 30, "/jobs/%ED%A0%80", "/sweeps/%00",
                 "/jobs?state=%ED%A0%80"):
        answer = api.get(path)
        assert 400 <= answer.status_code < 500, (path, answer.text)


# -- 2. limits ------------------------------------------------------------------------------

def rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS:"))


def test_60_mb_body_is_refused_without_being_read(api, queue_only):  # noqa: F811
    pid = queue_only.proc.pid
    before = rss_kb(pid)
    start = time.monotonic()
    answer = api.post("/sweeps", content=b" " * 60_000_000, headers=JSON)
    elapsed = time.monotonic() - start
    assert answer.status_code == 413 and "max-body-bytes" in answer.json()["detail"]
    assert (rss_kb(pid) - before) < 10_000, "the service grew by 10 MB or more"
    assert elapsed < 5
    # a streamed (chunked) body is counted as it comes
    def chunks():
        for _ in range(600):
            yield b" " * 100_000
    answer = api.post("/sweeps", content=chunks(), headers=JSON)
    assert answer.status_code == 413
    assert (rss_kb(pid) - before) < 10_000
    assert api.get("/healthz").status_code == 200


def raw_request(port: int, head: str) -> tuple[int, str]:
    """Send only a request's head over a socket; the status and body of the answer."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
        sock.sendall(head.encode())
        data = b""
        while b"\r\n\r\n" not in data or len(data.split(b"\r\n\r\n", 1)[1]) < 10:
            chunk = sock.recv(65536)
            if not chunk:
                break
            data += chunk
    status = int(data.split(b" ", 2)[1])
    return status, data.split(b"\r\n\r\n", 1)[1].decode()


def test_body_limit_before_token_and_token_before_parsing(start_service):  # noqa: F811
    svc = start_service(workers=0, token="s3cret", args=["--max-body-bytes", "4096"])
    # refused on the head alone: no body byte is sent at all
    status, body = raw_request(svc.port, "POST /sweeps HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                               "Content-Type: application/json\r\n"
                               "Content-Length: 70000000\r\n\r\n")
    assert status == 413 and "4096" in body
    with httpx.Client(base_url=svc.url, timeout=30) as anonymous:
        # an unparseable body without the token: 401, not a parse error
        assert post_raw(anonymous, "/sweeps", b"{not json").status_code == 401
        assert post_raw(anonymous, "/jobs", b"x" * 5000).status_code == 413
        assert anonymous.get("/healthz").status_code == 200
    with http(svc) as api:
        assert post_raw(api, "/sweeps", b"{not json").status_code == 422
        big = {"scene": "turek_hron", "params": {"case": "x" * 5000}}
        assert api.post("/jobs", json=big).status_code == 413
        assert api.post("/jobs", json={"scene": "turek_hron", "params": STEADY}
                        ).status_code == 201


def test_queued_jobs_are_capped(start_service):  # noqa: F811
    svc = start_service(workers=0, args=["--max-queued-jobs", "3"])
    with http(svc) as api:
        sweep = {"scene": "turek_hron", "base": STEADY, "vary": {"order": [2, 3]}}
        assert api.post("/sweeps", json=sweep).status_code == 201
        full = api.post("/sweeps", json=sweep)
        assert full.status_code == 429 and int(full.headers["Retry-After"]) >= 1
        assert "--max-queued-jobs" in full.json()["detail"]
        job = {"scene": "turek_hron", "params": STEADY}
        first = api.post("/jobs", json=job)
        assert first.status_code == 201
        assert api.post("/jobs", json=job).status_code == 429
        assert api.get("/healthz").json()["jobs"]["queued"] == 3
        api.post(f"/jobs/{first.json()['id']}/cancel")
        assert api.post("/jobs", json=job).status_code == 201


def test_list_routes_page(start_service):  # noqa: F811
    svc = start_service(workers=0)
    with http(svc) as api:
        ids = [api.post("/sweeps", json={"scene": "turek_hron", "base": STEADY,
                                         "vary": {"order": [2]}}).json()["id"]
               for _ in range(5)]
        seen, cursor = [], None
        while True:
            page = api.get("/sweeps", params={"limit": 2, **({"cursor": cursor} if cursor
                                                             else {})})
            assert page.status_code == 200 and len(page.json()) <= 2
            seen += [s["id"] for s in page.json()]
            cursor = page.headers.get("Next-Cursor")
            if cursor is None:
                break
        assert seen == ids[::-1]  # newest first, each once
        assert "Next-Cursor" not in api.get("/sweeps").headers
        jobs, cursor = [], None
        while True:
            page = api.get("/jobs", params={"limit": 3, **({"cursor": cursor} if cursor
                                                           else {})})
            jobs += [j["id"] for j in page.json()]
            cursor = page.headers.get("Next-Cursor")
            if cursor is None:
                break
        assert len(jobs) == len(set(jobs)) == 5
        for bad in ({"limit": 0}, {"limit": 5000}, {"cursor": "abc"}):
            assert api.get("/sweeps", params=bad).status_code == 422
        assert api.get("/jobs", params={"cursor": "x"}).status_code == 422


# -- 3. tokenless loopback made safe ----------------------------------------------------------

@pytest.mark.parametrize("host", ["evil.example.com", "evil.example.com:8000", "10.0.0.1",
                                  "127.0.0.1.evil.example.com", ""])
def test_foreign_host_is_400(api, queue_only, host):  # noqa: F811
    for path in ("/jobs", "/sweeps", "/healthz"):
        answer = api.get(path, headers={"Host": host})
        assert answer.status_code == 400 and "Host" in answer.json()["detail"]


@pytest.mark.parametrize("host", ["localhost", "localhost:{port}", "127.0.0.1:{port}",
                                  "[::1]:{port}", "LOCALHOST"])
def test_loopback_hosts_are_served(api, queue_only, host):  # noqa: F811
    answer = api.get("/sweeps", headers={"Host": host.format(port=queue_only.port)})
    assert answer.status_code == 200


def test_foreign_origin_cannot_change_state(api, queue_only):  # noqa: F811
    job_id = api.post("/jobs", json={"scene": "turek_hron", "params": STEADY}).json()["id"]
    for origin in ("http://evil.example.com", "null", "https://127.0.0.1.evil.example.com"):
        for path, body in ((f"/jobs/{job_id}/cancel", None),
                           ("/jobs", {"scene": "turek_hron", "params": STEADY})):
            answer = api.post(path, json=body, headers={"Origin": origin})
            assert answer.status_code == 403, (origin, path)
        assert api.get(f"/jobs/{job_id}", headers={"Origin": origin}).status_code == 200
    assert api.get(f"/jobs/{job_id}").json()["state"] == "queued"
    local = f"http://localhost:{queue_only.port}"
    answer = api.post(f"/jobs/{job_id}/cancel", headers={"Origin": local})
    assert answer.status_code == 200 and answer.json()["state"] == "cancelled"


def test_with_a_token_any_host_may_call(start_service):  # noqa: F811
    svc = start_service(workers=0, token="s3cret")
    with http(svc) as api:
        assert api.get("/sweeps", headers={"Host": "fsi.example.org"}).status_code == 200
    cmdline = Path(f"/proc/{svc.proc.pid}/cmdline").read_bytes()
    assert b"s3cret" not in cmdline  # EmbeddedService hands it over in FSI_TOKEN


def test_data_directory_is_private(api, queue_only):  # noqa: F811
    api.post("/jobs", json={"scene": "turek_hron", "params": STEADY})
    data = queue_only.data_dir
    assert stat.S_IMODE(data.stat().st_mode) == 0o700
    files = [p for p in data.rglob("*") if p.is_file()]
    assert {p.name for p in files} >= {"service.sqlite3", "service.lock"}
    for path in files:
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    for path in data.rglob("*"):
        if path.is_dir():
            assert stat.S_IMODE(path.stat().st_mode) & 0o077 == 0, path


def test_token_from_environment_or_file(tmp_path, capsys):
    assert parse([], env={"FSI_TOKEN": "from-env"}).token == "from-env"
    token_file = tmp_path / "token"
    token_file.write_text("from-file\n")
    assert parse(["--token-file", str(token_file)], env={}).token == "from-file"
    assert parse([], env={"FSI_TOKEN_FILE": str(token_file)}).token == "from-file"
    assert "warning" not in capsys.readouterr().err
    assert parse(["--token", "on-argv"], env={}).token == "on-argv"
    assert "other users" in capsys.readouterr().err
    for argv, message in ((["--token-file", str(tmp_path / "nope")], "--token-file"),
                          (["--token-file", str(token_file), "--token", "t"], "once")):
        with pytest.raises(SystemExit):
            parse(argv, env={})
        assert message in capsys.readouterr().err
    token_file.write_text("  \n")
    with pytest.raises(SystemExit):
        parse(["--token-file", str(token_file)], env={})
    assert "empty" in capsys.readouterr().err


# -- 4. durability ----------------------------------------------------------------------------

def test_locked_database_is_503(start_service):  # noqa: F811
    svc = start_service(workers=0, args=["--db-timeout-s", "0.5"])
    with http(svc) as api:
        holder = sqlite3.connect(svc.data_dir / "service.sqlite3", isolation_level=None)
        holder.execute("BEGIN EXCLUSIVE")
        try:
            answer = api.post("/jobs", json={"scene": "turek_hron", "params": STEADY})
            assert answer.status_code == 503 and answer.headers["Retry-After"] == "1"
            assert "locked" in answer.json()["detail"]
        finally:
            holder.execute("ROLLBACK")
            holder.close()
        assert api.post("/jobs", json={"scene": "turek_hron", "params": STEADY}
                        ).status_code == 201


def test_commits_are_synchronous_full(tmp_path):
    store = Store(tmp_path / "db.sqlite3")
    assert store._conn().execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL


def test_result_and_directory_flushed_before_the_commit(tmp_path, monkeypatch):
    from service.planning import plan_job

    store = Store(tmp_path / "db.sqlite3")
    job_id = store.create_job(plan_job("turek_hron", STEADY))
    job = store.claim("w1")
    from service.store import Lease

    lease = Lease(job_id, "w1", job["attempts"])
    tmp = tmp_path / "tmp.h5"
    tmp.write_bytes(b"result")
    (tmp_path / "results").mkdir()
    final = tmp_path / "results" / f"{job_id}.h5"
    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        return real_fsync(fd)

    def replace(src, dst):
        events.append(("rename", str(dst)))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    assert store.finish(lease, {"state": "succeeded"}, tmp, final)
    assert events == [("fsync", str(tmp)), ("rename", str(final)),
                      ("fsync", str(final.parent))]
    assert final.read_bytes() == b"result" and store.job(job_id)["has_result"]


def test_failure_writing_a_result_fails_the_job_and_keeps_the_worker(start_service):  # noqa: F811
    svc = start_service(workers=1)
    with http(svc) as api:
        worker = api.get("/healthz").json()["executor"]["workers"][0]
        tmp = svc.data_dir / "tmp"
        if tmp.is_dir():
            os.rmdir(tmp)
        tmp.write_text("a file where the worker writes its results: it cannot")
        job_id = api.post("/jobs", json={"scene": "turek_hron", "params": STEADY}).json()["id"]
        job = wait_job(api, job_id)
        assert job["state"] == "failed" and job["error"]["reason"] == "result_write_failed"
        assert job["attempts"] == 1 and job["result"] is None
        assert "tmp" in job["error"]["message"]
        tmp.unlink()
        job_id = api.post("/jobs", json={"scene": "turek_hron", "params": STEADY}).json()["id"]
        job = wait_job(api, job_id)
        assert job["state"] == "succeeded" and job["result"]
        after = api.get("/healthz").json()["executor"]["workers"][0]
        assert (after["id"], after["pid"]) == (worker["id"], worker["pid"])


# -- 5. retries and the schema -----------------------------------------------------------------

def test_idempotency_key_returns_the_first_answer(api):
    sweep = {"scene": "turek_hron", "base": STEADY, "vary": {"order": [2, 3]}}
    before = queued(api)
    key = {"Idempotency-Key": f"sweep-{time.time()}"}
    first = api.post("/sweeps", json=sweep, headers=key)
    again = api.post("/sweeps", json=sweep, headers=key)
    assert first.status_code == again.status_code == 201
    assert first.json() == again.json()
    assert queued(api) == before + 2
    other = api.post("/sweeps", json={**sweep, "vary": {"order": [4]}}, headers=key)
    entry = detail_of(other)[0]
    assert entry["loc"] == ["header", "Idempotency-Key"] and entry["allowed"]
    job = {"scene": "turek_hron", "params": STEADY}
    key = {"Idempotency-Key": f"job-{time.time()}"}
    answers = [api.post("/jobs", json=job, headers=key) for _ in range(3)]
    assert len({a.json()["id"] for a in answers}) == 1
    assert api.post("/jobs", json=job, headers={"Idempotency-Key": "x" * 201}
                    ).status_code == 422
    assert queued(api) == before + 3
    api.post(f"/sweeps/{first.json()['id']}/cancel")
    api.post(f"/jobs/{answers[0].json()['id']}/cancel")


def test_openapi_lists_the_error_answers(api):
    spec = api.get("/openapi.json").json()
    paths = spec["paths"]
    for method, path in (("post", "/sweeps"), ("post", "/jobs")):
        assert set(paths[path][method]["responses"]) >= {
            "201", "400", "401", "403", "413", "422", "429", "503"}
    for method, path in (("get", "/sweeps/{sweep_id}"), ("get", "/jobs/{job_id}"),
                         ("post", "/jobs/{job_id}/cancel"), ("get", "/jobs/{job_id}/result")):
        assert {"404", "422", "503"} <= set(paths[path][method]["responses"])
    assert "Retry-After" in paths["/jobs"]["post"]["responses"]["429"]["headers"]
    assert "ErrorEntry" in spec["components"]["schemas"]
    params = {p["name"] for p in paths["/sweeps"]["get"]["parameters"]}
    assert {"limit", "cursor"} <= params


def test_openapi_names_the_bearer_scheme_only_with_a_token(api, start_service):  # noqa: F811
    plain = api.get("/openapi.json").json()
    assert "securitySchemes" not in plain.get("components", {})
    assert all("security" not in op for path in plain["paths"].values()
               for op in path.values() if isinstance(op, dict))
    svc = start_service(workers=0, token="s3cret")
    with http(svc) as client:  # the schema itself needs no token
        guarded = client.get("/openapi.json").json()
    assert "HTTPBearer" in guarded["components"]["securitySchemes"]
    assert guarded["paths"]["/sweeps"]["post"]["security"] == [{"HTTPBearer": []}]


#: Statuses schemathesis may see for data its schema allows: the schema cannot say which
#: scene names and parameter values a scene accepts, so a valid-looking value may get 422.
SCHEMATHESIS_CONFIG = """
[checks.positive_data_acceptance]
expected-statuses = ["2xx", "401", "403", "404", "409", "422", "429"]
"""
SCHEMATHESIS_EXAMPLES = 10


def test_schemathesis_over_the_live_openapi_finds_nothing(start_service, tmp_path):  # noqa: F811
    """All of schemathesis's checks and phases, a bounded run with a fixed seed: no 5xx, no
    answer that breaks the schema, no undocumented status code or header."""
    svc = start_service(workers=0)
    config = tmp_path / "schemathesis.toml"
    config.write_text(SCHEMATHESIS_CONFIG)
    start = time.monotonic()
    run = subprocess.run([sys.executable, "-m", "schemathesis.cli", "--config-file", str(config),
                          "run", f"{svc.url}/openapi.json", "--checks", "all", "--max-examples",
                          str(SCHEMATHESIS_EXAMPLES), "--seed", "34", "--workers", "1",
                          "--no-shrink", "--no-color", "--generation-database", "none"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=240)
    elapsed = time.monotonic() - start
    assert run.returncode == 0, run.stdout[-6000:] + run.stderr[-2000:]
    generated, passed = re.search(r"(\d+) generated, (\d+) passed", run.stdout).groups()
    assert int(generated) == int(passed) > 100, run.stdout[-2000:]
    assert elapsed < 60
    assert svc.proc.poll() is None and svc.client().health()["status"] == "ok"


def test_405_names_every_method_of_the_path(api):
    answer = api.request("DELETE", "/jobs")
    assert answer.status_code == 405 and answer.headers["Allow"] == "GET, POST"
    assert api.get("/jobs", params={"cursor": "9" * 19}).status_code == 422  # past int64


def test_client_follows_the_pages(start_service):  # noqa: F811
    svc = start_service(workers=0)
    client = svc.client()
    ids = [client.submit_job("turek_hron", STEADY)["id"] for _ in range(3)]
    assert [j["id"] for j in client.jobs()] == ids
    assert [j["id"] for j in client._all("/jobs?limit=1")] == ids
    assert client.jobs("running") == [] and client.sweeps() == []


NASTY = ["NaN", "-Infinity", "1e309", "1e-400", "-0", "9" * 400, "-" + "9" * 4000, "true",
         "null", '""', '"\\ud800"', '"\\udfff\\ud800"', '"\\u0000"', '"CSM1"', "2", "2.5",
         "[]", "{}", '"' + "é" * 300 + '"', "[NaN]", '{"a": NaN}', "0.01", "3"]
KEYS = ['"order"', '"dt"', '"case"', '"vtk"', '"level"', '"\\ud800"', '""', '"x"',
        '"end_time"', '"theta_shift"']


def nasty_body(rng) -> str:
    def value(depth=0):
        if depth < 2 and rng.random() < 0.2:
            return "[" + ", ".join(value(depth + 1) for _ in range(rng.randint(0, 3))) + "]"
        if depth < 2 and rng.random() < 0.1:
            return "{" + ", ".join(f"{rng.choice(KEYS)}: {value(depth + 1)}"
                                   for _ in range(rng.randint(0, 3))) + "}"
        return rng.choice(NASTY)

    def mapping(lists=False):
        items = [f"{rng.choice(KEYS)}: " + ("[" + ", ".join(value() for _ in range(
            rng.randint(0, 3))) + "]" if lists and rng.random() < 0.8 else value())
            for _ in range(rng.randint(0, 4))]
        return "{" + ", ".join(items) + "}"

    scene = rng.choice(['"turek_hron"', '"turek_hron"', '"nope"', '"\\ud800"', "NaN", "1"])
    fields = [f'"scene": {scene}']
    if rng.random() < 0.5:
        fields += [f'"base": {mapping()}', f'"vary": {mapping(lists=True)}']
    else:
        fields += [f'"params": {mapping()}']
    rng.shuffle(fields)
    return "{" + ", ".join(fields) + "}"


def test_random_nasty_bodies_never_get_a_server_error(api):
    import random

    rng = random.Random(34)
    created = []
    for _ in range(300):
        body = nasty_body(rng)
        path = rng.choice(["/jobs", "/sweeps"])
        answer = post_raw(api, path, body)
        assert answer.status_code < 500, (path, body, answer.text[:300])
        decoded = json.loads(answer.content.decode("utf-8"),
                             parse_constant=lambda c: pytest.fail(f"{c} in an answer"))
        if answer.status_code == 201:
            created.append((path, decoded["id"]))
        else:
            assert 400 <= answer.status_code < 500 and decoded["detail"], body
    for path, ident in created:
        cancel = api.post(f"{path}/{ident}/cancel")
        assert cancel.status_code == 200
        assert api.get(f"{path}/{ident}").status_code == 200


def test_files_left_readable_are_made_private(start_service, tmp_path):  # noqa: F811
    data = tmp_path / "data"
    (data / "results").mkdir(parents=True)
    old = data / "results" / "old.h5"
    old.write_bytes(b"x")
    os.chmod(data, 0o755)
    os.chmod(data / "results", 0o755)
    os.chmod(old, 0o644)
    start_service(workers=0, data_dir=data)
    assert stat.S_IMODE(data.stat().st_mode) == 0o700
    assert stat.S_IMODE((data / "results").stat().st_mode) == 0o700
    assert stat.S_IMODE(old.stat().st_mode) == 0o600


@pytest.mark.parametrize("params", [{"case": "CSM3", "end_time": 1e308, "dt": 5e-324},
                                    {"case": "CSM3", "end_time": 2e4, "dt": 0.01}])
def test_a_run_of_too_many_steps_is_refused_before_it_is_queued(api, params):
    answer = api.post("/jobs", json={"scene": "turek_hron", "params": params})
    assert answer.status_code == 422
    detail = answer.json()["detail"][0]
    assert detail["loc"][-1] == "params" and "time steps" in detail["msg"]
    assert "--max-steps" in detail["msg"]
    sweep = api.post("/sweeps", json={"scene": "turek_hron", "base": {"case": "CSM3"},
                                      "vary": {"end_time": [6.0, 2e4]}})
    assert sweep.status_code == 422 and "time steps" in sweep.json()["detail"][0]["msg"]


def test_a_run_within_the_steps_bound_is_queued(api):
    answer = api.post("/jobs", json={"scene": "turek_hron",
                                     "params": {"case": "CSM3", "end_time": 6.0}})
    assert answer.status_code == 201
