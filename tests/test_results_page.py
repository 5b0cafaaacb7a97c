"""The results page: real services, real HTTP, real jobs and a real headless Chromium.

The browser tests drive Debian's ``chromium`` through ``chromium-driver`` (Selenium with
their paths: nothing is downloaded) and skip, saying why, where either is missing.
Screenshots of the pages are saved under the test's temporary directory.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from pathlib import Path

import pytest
from service_fixtures import STEADY, http, start_service, wait_for, wait_job, wait_sweep  # noqa: F401

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
#: Unsteady solid solve of about 3 s per simulated second: long enough to see progress.
WATCHABLE = {"case": "CSM3", "order": 2, "dt": 0.01}
#: The flags that work on a closed network (no background connections, no sandbox as root).
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--window-size=1300,1400"]


# ---- HTTP only --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def svc(tmp_path_factory):
    from service.client import EmbeddedService

    with EmbeddedService(tmp_path_factory.mktemp("results-page"), workers=2) as service:
        yield service


@pytest.fixture(scope="module")
def api(svc):
    with http(svc) as client:
        yield client


def test_shell_and_static_files(api):
    for path in ("/", "/ui/new", "/ui/sweeps/abc", "/ui/jobs/abc"):
        page = api.get(path)
        assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
        csp = page.headers["content-security-policy"]
        assert "default-src 'self'" in csp and "connect-src 'self'" in csp
        assert "http://" not in page.text and "https://" not in page.text  # no other host
    for path, kind in (("/static/app.js", "javascript"), ("/static/style.css", "css"),
                       ("/static/vendor/uPlot-1.6.32.iife.min.js", "javascript"),
                       ("/static/vendor/uPlot-1.6.32.min.css", "css")):
        answer = api.get(path)
        assert answer.status_code == 200 and kind in answer.headers["content-type"], path
    assert api.get("/static/nope.js").status_code == 404
    docs = api.get("/docs")  # Swagger UI from the service, not from a CDN
    assert docs.status_code == 200 and "/static/vendor/swagger-ui-5.36.0/" in docs.text
    assert "cdn" not in docs.text.lower() and api.get("/redoc").status_code == 404
    assert api.get("/static/vendor/swagger-ui-5.36.0/swagger-ui-bundle.js").status_code == 200
    assert "/jobs/{job_id}/series" in api.get("/openapi.json").json()["paths"]


def test_static_files_ship_in_the_package():
    """pyproject.toml's package data names every file of service/static (so a
    non-editable install serves the page)."""
    import fnmatch

    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

    root = Path(__file__).resolve().parents[1]
    patterns = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["service"]
    static = root / "service" / "static"
    files = [p.relative_to(root / "service").as_posix() for p in static.rglob("*") if p.is_file()]
    assert len(files) >= 7
    unshipped = [f for f in files if not any(fnmatch.fnmatchcase(f, pat) and
                                             f.count("/") == pat.count("/") for pat in patterns)]
    assert unshipped == []


def test_series_route(api, tmp_path):
    from workbench.result import Result

    missing = api.get("/jobs/nope/series")
    assert missing.status_code == 404 and "nope" in missing.json()["detail"]
    job_id = api.post("/jobs", json={"scene": "turek_hron",
                                     "params": {**WATCHABLE, "end_time": 0.1}}).json()["id"]
    wait_job(api, job_id)
    series = api.get(f"/jobs/{job_id}/series")
    assert series.status_code == 200
    body = series.json()
    assert body["job_id"] == job_id and body["status"] == "succeeded"
    path = tmp_path / "r.h5"
    path.write_bytes(api.get(f"/jobs/{job_id}/result").content)
    result = Result.from_hdf5(path)
    assert set(body["series"]) == set(result.series) and "time" in body["series"]
    for name, values in result.series.items():
        assert body["series"][name] == pytest.approx(values.tolist()), name
    # the Turek-Hron benchmark's values the run was compared with
    assert body["reference"] == result.metadata["reference"]
    assert body["reference"]["uy_A_mean"] == pytest.approx(-0.063607)


@pytest.fixture(scope="module")
def vtk_job(api) -> str:
    """A finished job that wrote VTK files."""
    job_id = api.post("/jobs", json={"scene": "turek_hron", "params": {
        **WATCHABLE, "end_time": 0.1, "vtk": True, "vtk_every": 5}}).json()["id"]
    assert wait_job(api, job_id)["state"] == "succeeded"
    return job_id


def test_vtk_zip(api, vtk_job):
    import io
    import zipfile

    plain = api.post("/jobs", json={"scene": "turek_hron", "params": STEADY}).json()["id"]
    wait_job(api, plain)
    assert api.get(f"/jobs/{vtk_job}/series").json()["vtk"] == f"/jobs/{vtk_job}/vtk.zip"
    answer = api.get(f"/jobs/{vtk_job}/vtk.zip")
    assert answer.status_code == 200 and answer.headers["content-type"] == "application/zip"
    names = zipfile.ZipFile(io.BytesIO(answer.content)).namelist()
    assert f"{vtk_job}/fields.pvd" in names and any(n.endswith(".vtu") for n in names), names
    assert not any(n.endswith(".h5") for n in names)
    assert api.get(f"/jobs/{plain}/series").json()["vtk"] is None
    none = api.get(f"/jobs/{plain}/vtk.zip")
    assert none.status_code == 404 and "wrote no VTK files" in none.json()["detail"]
    assert api.get("/jobs/nope/vtk.zip").status_code == 404


def test_series_route_before_a_result(start_service, tmp_path):  # noqa: F811
    queued = start_service(workers=0, data_dir=tmp_path / "queued")
    with http(queued) as client:
        job_id = client.post("/jobs", json={"scene": "turek_hron", "params": STEADY}).json()["id"]
        answer = client.get(f"/jobs/{job_id}/series")
        assert answer.status_code == 404
        assert answer.json()["detail"] == (f"job {job_id!r} has no result yet (state queued), "
                                           "so no series")


def test_overview(api):
    created = api.post("/sweeps", json={"scene": "turek_hron", "base": {"case": "CSM1"},
                                        "vary": {"order": [2, 3]}}).json()
    wait_sweep(api, created["id"])
    entry = next(s for s in api.get("/overview").json() if s["id"] == created["id"])
    assert entry["scene"] == "turek_hron" and entry["vary"] == {"order": [2, 3]}
    assert entry["state"] == "succeeded" and (entry["done"], entry["total"]) == (2, 2)
    assert entry["started_at"] >= entry["created_at"] and 0 < entry["wall_time_s"] < 120
    reference = api.get(f"/sweeps/{created['id']}/reference").json()
    assert set(reference) == set(created["job_ids"])
    assert all(r == {"ux_A": -0.00718767, "uy_A": -0.0661023} for r in reference.values())
    missing = api.get("/sweeps/nope/reference")
    assert missing.status_code == 404 and "nope" in missing.json()["detail"]


def test_token_guards_data_not_pages(start_service, tmp_path):  # noqa: F811
    guarded = start_service(workers=0, token="s3cret", data_dir=tmp_path / "guarded")
    with http(guarded, token="") as anonymous:
        assert anonymous.get("/").status_code == 200  # the shell holds no data
        assert anonymous.get("/static/app.js").status_code == 200
        for path in ("/overview", "/jobs/x/series"):
            assert anonymous.get(path).status_code == 401, path
    with http(guarded) as client:
        assert client.get("/overview").status_code == 200


# ---- in the browser -------------------------------------------------------------------

def _skip_reason() -> str | None:
    if not CHROMIUM.exists() or not CHROMEDRIVER.exists():
        return (f"no {CHROMIUM} or {CHROMEDRIVER}: install Debian's chromium and "
                "chromium-driver (apt-get install chromium chromium-driver), as .ci/run does")
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    return None


class Browser:
    """A headless Chromium driven by Selenium, which records every request it makes."""

    def __init__(self, profile: Path):
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        options = webdriver.ChromeOptions()
        options.binary_location = str(CHROMIUM)
        for flag in CHROMIUM_FLAGS:
            options.add_argument(flag)
        options.add_argument(f"--user-data-dir={profile}")
        options.set_capability("goog:loggingPrefs", {"performance": "ALL", "browser": "ALL"})
        self.driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
        self.driver.set_page_load_timeout(30)
        self.requests: list[tuple[str, str]] = []
        self.headers: dict[str, dict] = {}  # URL -> headers of its last request

    def urls(self) -> list[tuple[str, str]]:
        """Every request so far as (URL, URL of the document that made it), from the
        DevTools log."""
        for entry in self.driver.get_log("performance"):
            message = json.loads(entry["message"])["message"]
            if message["method"] == "Network.requestWillBeSent":
                params = message["params"]
                self.requests.append((params["request"]["url"], params.get("documentURL", "")))
                self.headers[params["request"]["url"]] = params["request"].get("headers", {})
        return self.requests

    def js(self, script: str, *args):
        return self.driver.execute_script(script, *args)

    def find(self, css: str):
        from selenium.webdriver.common.by import By

        return self.driver.find_element(By.CSS_SELECTOR, css)

    def find_all(self, css: str):
        from selenium.webdriver.common.by import By

        return self.driver.find_elements(By.CSS_SELECTOR, css)

    def wait(self, predicate, timeout: float = 60, what: str = "the page"):
        def check():
            try:
                return predicate()
            except Exception:  # an element replaced while we looked: look again
                return None
        return wait_for(check, timeout, interval=0.1, what=what)

    def click(self, css: str, timeout: float = 10) -> None:
        """Click the element ``css`` once it is there (again if the page redrew it
        meanwhile: polled parts are replaced every second)."""
        def clicked():
            self.find(css).click()
            return True
        self.wait(clicked, timeout, f"{css} to click")

    def text(self, css: str) -> str:
        return self.find(css).text

    def quit(self):
        self.driver.quit()


@pytest.fixture
def browser(tmp_path):
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    b = Browser(tmp_path / "chromium-profile")
    yield b
    b.quit()
    shutil.rmtree(tmp_path / "chromium-profile", ignore_errors=True)


def only_the_service(browser: Browser, svc) -> None:
    """Every request the page made went to the service (no CDN, no other host)."""
    requests = browser.urls()
    ours = [url for url, document in requests if document.startswith(svc.url + "/")]
    assert len(ours) > 5, requests
    # the service's pages ask the service only
    others = [url for url in ours if not url.startswith((svc.url + "/", "data:", "blob:"))]
    assert others == [], others
    # and nothing in the browser went to the network elsewhere (chrome:// is the browser's
    # own start page, not the network)
    network = [url for url, _ in requests if url.split(":", 1)[0] in ("http", "https", "ws",
                                                                      "wss", "ftp")]
    assert all(url.startswith(svc.url + "/") for url in network), network
    entries = browser.js("return performance.getEntriesByType('resource').map(e => e.name)")
    assert all(e.startswith(svc.url + "/") for e in entries), entries


def table_of(browser: Browser, css: str = "#sweep-table") -> tuple[list[str], list[list[str]]]:
    return browser.js("""
        const t = document.querySelector(arguments[0]);
        return [[...t.tHead.rows[0].cells].map(c => c.textContent),
                [...t.tBodies[0].rows].map(r => [...r.cells].map(c => c.textContent))];""", css)


def same(shown: str, value) -> bool:
    """A table cell shows ``value`` (numbers to the 6 digits the page prints)."""
    if value is None:
        return shown == ""
    if isinstance(value, float):
        return math.isclose(float(shown), value, rel_tol=1e-5)
    return shown == str(value) or shown == value


def fill(browser: Browser, css: str, text: str) -> None:
    field = browser.find(css)
    field.clear()
    field.send_keys(text)


def test_submit_watch_and_inspect_a_sweep(svc, api, browser, tmp_path):
    shots = tmp_path / "screenshots"
    shots.mkdir()
    browser.driver.get(svc.url + "/")
    browser.wait(lambda: browser.find("#sweeps"), what="the list of sweeps")
    browser.click("header a[href='/ui/new']")
    browser.wait(lambda: browser.find("#base-case"), what="the form")
    # a bad value: the server's 422 shows next to the field it names
    fill(browser, "#base-case", "CSM3")
    fill(browser, "#base-order", "9")
    fill(browser, "#base-dt", "0.01")
    fill(browser, "#vary-end_time", "1.0, 1.6")
    before = len(api.get("/sweeps").json())
    browser.find("#submit").click()
    message = browser.wait(lambda: browser.text("#err-order"), 30, "the 422 next to order")
    assert "order" in message and "<= 6" in message, message
    assert browser.text("#err-end_time") == "" and browser.driver.current_url.endswith("/ui/new")
    assert len(api.get("/sweeps").json()) == before  # nothing queued
    browser.driver.save_screenshot(str(shots / "form-422.png"))
    # the good sweep: 2 jobs, then its page shows the progress moving
    fill(browser, "#base-order", "2")
    browser.find("#submit").click()
    browser.wait(lambda: "/ui/sweeps/" in browser.driver.current_url, 30, "the sweep's page")
    sweep_id = browser.driver.current_url.rsplit("/", 1)[1]
    sweep = api.get(f"/sweeps/{sweep_id}").json()
    assert sweep["base"] == WATCHABLE and sweep["vary"] == {"end_time": [1.0, 1.6]}
    seen, estimates = set(), []

    def progress_moved():
        overall = browser.text("#overall")
        for cell in browser.find_all(".running-sim"):
            if cell.text != "starting":
                seen.add(cell.text)
                estimates.append("left" in overall)
        return len(seen) >= 2 and any(estimates)
    browser.wait(progress_moved, 90, "the simulated time to advance, with the time left")
    browser.driver.save_screenshot(str(shots / "sweep-running.png"))
    browser.wait(lambda: browser.find("main").get_attribute("data-ready") == "done", 120,
                 "the sweep to finish")
    # the table and the plots hold the values of /sweeps/{id}/table?format=json
    table = api.get(f"/sweeps/{sweep_id}/table?format=json").json()
    browser.wait(lambda: len(table_of(browser)[1]) == 2 and
                 all(r[table["columns"].index("status")] == "succeeded"
                     for r in table_of(browser)[1]), 10, "the finished table")
    columns, rows = table_of(browser)
    assert columns[:-1] == table["columns"]
    for shown, row in zip(rows, table["rows"], strict=True):
        for c, cell in zip(table["columns"], shown[:-1], strict=True):  # last: cancel
            if c == "job_id":
                assert row[c].startswith(cell)
            else:
                assert same(cell, row[c]), (c, cell, row[c])
    reference = api.get(f"/sweeps/{sweep_id}/reference").json()
    plots = {p.get_attribute("data-title"): p for p in browser.find_all(".plot")}
    quantities = [c for c in table["columns"]
                  if c not in ("end_time", "status", "wall_time_s", "job_id")]
    assert set(plots) == set(quantities)
    for q in quantities:
        canvas = plots[q].find_elements("css selector", "canvas")
        assert canvas and canvas[0].size["width"] > 100, q
        data = json.loads(plots[q].get_attribute("data-values"))
        expected = [r[q] for r in sorted(table["rows"], key=lambda r: r["end_time"])]
        assert data[0] == [1.0, 1.6] and data[1] == expected, q
        # the published value beside the curve (dashed)
        in_order = sorted(table["rows"], key=lambda r: r["end_time"])
        assert json.loads(plots[q].get_attribute("data-reference")) == [
            [reference[r["job_id"]][q] for r in in_order]], q
        assert int(plots[q].get_attribute("data-points")) == sum(v is not None for v in expected)
    assert any(int(p.get_attribute("data-points")) == 2 for p in plots.values())
    browser.driver.save_screenshot(str(shots / "sweep.png"))
    # a job's page: state, parameters and its series plots
    job_id = table["rows"][1]["job_id"]
    browser.click(f"#sweep-table a[href='/ui/jobs/{job_id}']")
    browser.wait(lambda: browser.find("main").get_attribute("data-ready") == "done" and
                 browser.find_all("#series .plot canvas"), 30, "the job's series plots")
    assert browser.text("#job-state") == "succeeded"
    assert browser.find("#download").text == "Download the HDF5 result"
    details = browser.text("#details")
    assert "reference" in details and "rel. error" in details
    series = api.get(f"/jobs/{job_id}/series").json()["series"]
    titles = [p.get_attribute("data-title") for p in browser.find_all("#series .plot")]
    assert titles == [n for n in series if n != "time"]
    uy = browser.find("#series .plot[data-title='uy_A']")
    assert json.loads(uy.get_attribute("data-values")) == [series["time"], series["uy_A"]]
    assert int(uy.get_attribute("data-points")) == len(series["time"]) > 100
    browser.driver.save_screenshot(str(shots / "job.png"))
    only_the_service(browser, svc)
    assert browser.driver.get_cookies() == []
    for shot in shots.iterdir():
        assert shot.stat().st_size > 10_000, shot


def test_failed_job_page_shows_the_typed_error(svc, api, browser, tmp_path):
    job_id = api.post("/jobs", json={"scene": "turek_hron", "params": {
        **WATCHABLE, "end_time": 0.1, "newton_max_iterations": 1}}).json()["id"]
    job = wait_job(api, job_id)
    assert job["state"] == "failed"
    error = job["error"]
    assert error["reason"] == "newton_divergence" and error["residuals"]
    browser.driver.get(f"{svc.url}/ui/jobs/{job_id}")
    browser.wait(lambda: browser.find("main").get_attribute("data-ready") == "done", 30,
                 "the job's page")
    assert browser.text("#job-state") == "failed"
    shown = browser.text("#job-error")
    assert "Error: newton_divergence" in shown and error["message"] in shown
    assert f"at t = {error['time']} s, step {error['step']}" in shown
    residuals = browser.find("#job-error .plot[data-title='Newton residuals']")
    assert json.loads(residuals.get_attribute("data-values"))[1] == error["residuals"]
    browser.driver.save_screenshot(str(tmp_path / "failed-job.png"))
    # an unknown sweep or job: the service's 404 on the page
    for page, detail in (("/ui/sweeps/nope", "no sweep 'nope'"),
                         ("/ui/jobs/nope", "no job 'nope'")):
        browser.driver.get(svc.url + page)
        assert browser.wait(lambda: browser.text("#page-error"), 10, "the 404") == detail
    only_the_service(browser, svc)


def test_job_page_links_the_vtk_zip(svc, vtk_job, browser):
    browser.driver.get(f"{svc.url}/ui/jobs/{vtk_job}")
    link = browser.wait(lambda: browser.find("#vtk"), 30, "the VTK link")
    assert link.text == "Download the VTK files (zip, for ParaView)"
    only_the_service(browser, svc)


def test_sweep_page_of_25_jobs_loads_fast_while_workers_are_busy(svc, api, browser):
    busy = api.post("/sweeps", json={"scene": "turek_hron", "base": WATCHABLE,
                                     "vary": {"end_time": [5.0, 5.0]}}).json()
    big = api.post("/sweeps", json={"scene": "turek_hron", "base": {"case": "CSM1"},
                                    "vary": {"order": [2, 3, 4, 5, 6],
                                             "level": [0, 1, 2, 3, 4]}}).json()
    assert big["total"] == 25
    def running() -> int:
        return api.get(f"/sweeps/{busy['id']}").json()["progress"]["counts"]["running"]
    try:
        wait_for(lambda: running() == 2, 30, what="both workers busy")
        browser.driver.get(svc.url + "/")  # from the list, as a user comes
        browser.wait(lambda: browser.find(f"a[href='/ui/sweeps/{big['id']}']"), 10, "the list")
        times = []
        for _ in range(3):
            browser.driver.get(f"{svc.url}/ui/sweeps/{big['id']}")
            browser.wait(lambda: browser.find("main").get_attribute("data-plotted-at"), 10,
                         "the plots")
            times.append(float(browser.find("main").get_attribute("data-plotted-at")) / 1000)
            assert len(browser.find_all(".plot canvas")) == 2  # ux_A, uy_A
            assert len(table_of(browser)[1]) == 25
        assert running() == 2
        print("navigation to drawn plots of a 25-job sweep:",
              ", ".join(f"{t:.3f}" for t in times), "s")
        assert sorted(times)[1] < 1.0, times
        # two varied parameters: one curve per level
        data = json.loads(browser.wait(lambda: browser.js(
            "return document.querySelector(\".plot[data-title='uy_A']\").dataset.values"),
            10, "the plot's values"))
        assert data[0] == [2, 3, 4, 5, 6] and len(data) == 1 + 5
        # the cancel buttons: one job, then the sweep
        browser.click(".cancel-job")
        wait_for(lambda: api.get(f"/sweeps/{big['id']}").json()["progress"]["counts"]["cancelled"]
                 == 1, 30, what="the job cancelled from the page")
        browser.click("#cancel-sweep")
        browser.wait(lambda: browser.text("#sweep-state") == "cancelled", 30, "the sweep cancelled")
        assert api.get(f"/sweeps/{big['id']}").json()["state"] == "cancelled"
        only_the_service(browser, svc)
    finally:  # free the workers for the next tests
        for sweep in (big, busy):
            api.post(f"/sweeps/{sweep['id']}/cancel")
            wait_sweep(api, sweep["id"])


def test_token_asked_once_and_never_a_cookie(start_service, browser, tmp_path):  # noqa: F811
    guarded = start_service(workers=1, token="s3cret-token", data_dir=tmp_path / "guarded")
    with http(guarded) as client:
        created = client.post("/sweeps", json={"scene": "turek_hron", "base": {"case": "CSM1"},
                                               "vary": {"order": [2, 3]}}).json()
        wait_sweep(client, created["id"])
    browser.driver.get(guarded.url + "/")
    browser.wait(lambda: browser.find("#login"), 30, "the login")
    assert browser.find_all("#sweeps") == []
    fill(browser, "#token", "wrong")
    browser.find("#login button").click()
    browser.wait(lambda: "refused" in browser.text("#login"), 30, "the refusal")
    fill(browser, "#token", "s3cret-token")
    browser.find("#login button").click()
    browser.click(f"a[href='/ui/sweeps/{created['id']}']", 30)
    browser.wait(lambda: browser.find("main").get_attribute("data-ready") == "done", 30,
                 "the sweep's page")
    assert len(table_of(browser)[1]) == 2
    assert all(int(p.get_attribute("data-points")) == 2 for p in browser.find_all(".plot"))
    # asked once: a new page of the same tab needs no login, and a sweep submitted
    # through the form runs
    browser.driver.get(guarded.url + "/ui/new")
    browser.wait(lambda: browser.find("#base-case"), 30, "the form")
    assert browser.find_all("#login") == []
    fill(browser, "#base-case", "CSM1")
    fill(browser, "#vary-order", "2, 3")
    browser.find("#submit").click()
    browser.wait(lambda: browser.find("main").get_attribute("data-ready") == "done" and
                 "/ui/sweeps/" in browser.driver.current_url, 60, "the new sweep to finish")
    new_id = browser.driver.current_url.rsplit("/", 1)[1]
    assert new_id != created["id"] and len(table_of(browser)[1]) == 2
    assert browser.text("#sweep-state") == "succeeded"
    # the token went as the bearer header, never in a cookie
    urls = browser.urls()
    assert browser.driver.get_cookies() == [] and browser.js("return document.cookie") == ""
    api_calls = [u for u, _ in urls if u.startswith(guarded.url + "/sweeps")]
    assert api_calls and all(browser.headers[u].get("Authorization") == "Bearer s3cret-token"
                             for u in api_calls)
    assert all("Cookie" not in h and "cookie" not in h for h in browser.headers.values())
    only_the_service(browser, guarded)


def test_swagger_ui_works_offline(svc, browser):
    browser.driver.get(svc.url + "/docs")
    operations = browser.wait(lambda: browser.find_all(".swagger-ui .opblock"), 30,
                              "Swagger UI's operations")
    assert len(operations) >= 10
    assert "/jobs/{job_id}/series" in browser.text(".swagger-ui")
    only_the_service(browser, svc)


def test_client_bar_moves_with_the_running_jobs(api, svc, monkeypatch):
    """The command-line bar of a sweep advances with the simulated time, not per job."""
    import service.client as client_module

    seen: list[float] = []
    moved: list[float] = []
    real = client_module._progress_bar

    def recording(enabled):
        bar = real(enabled)
        refresh = bar.refresh

        def record(*args, **kwargs):
            seen.append(bar.n)
            if 0 < bar.n < 1:
                moved.append(time.monotonic())
            return refresh(*args, **kwargs)
        bar.refresh = record
        return bar
    monkeypatch.setattr(client_module, "_progress_bar", recording)
    wait_for(lambda: api.get("/healthz").json()["jobs"]["running"] == 0, 60,
             what="the workers free")
    created = api.post("/sweeps", json={"scene": "turek_hron", "base": WATCHABLE,
                                        "vary": {"end_time": [0.6, 0.8]}}).json()
    start = time.monotonic()
    info = svc.client().wait(created["id"], timeout=120, poll=0.2)
    assert info["state"] == "succeeded"
    first_move = next(i for i, n in enumerate(seen) if n > 0)
    assert 0 < seen[first_move] < 1, seen  # moved before any job finished
    assert seen == sorted(seen) and seen[-1] == 2, seen
    assert moved[0] - start < 30
