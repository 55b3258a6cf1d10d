"""The web page (/ui/) driven in headless Chromium: submit through the form, watch the progress
bar move and the plots appear, cancel a job, and find that another key sees none of it.

Each test saves screenshots in its pytest tmp folder (``pytest --basetemp DIR`` keeps them
where you like); the cancel and list tests run in a 400 px wide window.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from service_helpers import (
    API_KEYS,
    LONG_STEPS,
    needs_solver,
    suspension_channel,
    tiny_case,
    wait_until,
)

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
pytestmark = [
    needs_solver,
    pytest.mark.skipif(
        not (CHROMIUM and CHROMEDRIVER),
        reason="chromium and chromium-driver are not installed (make deps installs them)",
    ),
]

ALICE, BOB = API_KEYS
BOGUS = "not-a-key-of-this-service"
#: Steps of the submitted job: about 7 s on the tiny grid, so the bar moves several times.
WATCH_STEPS = 100_000


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for arg in (
        "--headless=new",
        "--no-sandbox",  # root, in a container
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--no-first-run",
        "--window-size=1280,1000",
    ):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    yield driver
    driver.quit()


def js(driver: Any, script: str, *args: Any) -> Any:
    return driver.execute_script(script, *args)


def text(driver: Any, selector: str) -> str:
    return str(
        js(
            driver,
            "const e = document.querySelector(arguments[0]); return e ? e.textContent : ''",
            selector,
        )
    )


def wait_js(driver: Any, script: str, timeout: float, what: str) -> Any:
    return wait_until(lambda: js(driver, script), timeout, interval=0.1, what=what)


def use_key(driver: Any, key: str) -> None:
    """Enter a key in the header's form, the way a user does (the page reloads)."""
    driver.find_element("id", "key-change").click()
    box = driver.find_element("id", "key-input")
    box.clear()
    box.send_keys(key)
    driver.find_element("id", "key-save").click()
    wait_until(
        lambda: js(
            driver,
            "return document.readyState === 'complete' && "
            "localStorage.getItem('lbdem.apiKey') === arguments[0] && "
            "document.querySelector('#key-state').textContent.endsWith(arguments[1])",
            key,
            key[-4:],
        ),
        10,
        what="the key in use",
    )


def shoot(driver: Any, path: Path) -> None:
    """A screenshot of the whole page (the window grown to the page's height for it)."""
    size = driver.get_window_size()
    chrome = size["height"] - js(driver, "return window.innerHeight")
    height = js(driver, "return document.documentElement.scrollHeight")
    driver.set_window_size(size["width"], min(height + chrome, 5000))
    time.sleep(0.2)
    driver.save_screenshot(str(path))
    driver.set_window_size(size["width"], size["height"])
    assert path.stat().st_size > 1000


def api_get(api_url: str, path: str, key: str) -> httpx.Response:
    return httpx.get(f"{api_url}{path}", headers={"X-API-Key": key}, timeout=10)


def api_ids(api_url: str, key: str, status: str | None = None) -> list[str]:
    query = f"&status={status}" if status else ""
    r = api_get(api_url, f"/jobs?limit=1000{query}", key)
    assert r.status_code == 200, r.text
    return [j["id"] for j in r.json()["data"]]


def row_ids(driver: Any) -> list[str]:
    return list(
        js(
            driver,
            "return [...document.querySelectorAll('#jobs tbody tr')].map(r => r.dataset.jobId)",
        )
    )


def submit_api(api_url: str, key: str, case: dict[str, Any]) -> str:
    r = httpx.post(f"{api_url}/jobs", json={"case": case}, headers={"X-API-Key": key}, timeout=60)
    assert r.status_code == 201, r.text
    return str(r.json()["id"])


def wait_api_status(api_url: str, job_id: str, key: str, wanted: set[str], timeout: float) -> Any:
    def reached() -> Any:
        job = api_get(api_url, f"/jobs/{job_id}", key).json()
        return job if job["status"] in wanted else None

    return wait_until(reached, timeout, interval=0.2, what=f"job {job_id} in {wanted}")


def test_submit_watch_progress_and_plots(
    browser: Any, api_url: str, cases_dir: Path, tmp_path: Path
) -> None:
    d = browser
    d.set_window_size(1280, 1000)
    d.get(f"{api_url}/ui/submit")
    use_key(d, ALICE)
    before = set(api_ids(api_url, ALICE))

    from selenium.webdriver.support.select import Select

    wait_js(d, "return document.querySelector('#case-select option[value=demo]')", 10, "cases")
    Select(d.find_element("id", "case-select")).select_by_value("demo")
    wait_js(
        d, "return document.querySelector('#case-yaml').value.includes('name: demo')", 10, "yaml"
    )
    d.find_element("id", "overrides").send_keys(f"run.steps = {WATCH_STEPS}")
    assert d.find_element("id", "submit-btn").get_attribute("disabled") is not None
    d.find_element("id", "check-btn").click()
    wait_js(
        d,
        "return !document.querySelector('#check-section').hidden && "
        "document.querySelector('#check-verdict')",
        30,
        "the check report",
    )
    assert text(d, "#check-verdict") == "the solver accepts the case"
    assert str(WATCH_STEPS) in text(d, "#check-report")  # the override reached the solver
    shoot(d, tmp_path / "submit.png")
    d.find_element("id", "submit-btn").click()
    shown = wait_js(d, "return document.querySelector('#submitted-id').textContent", 30, "job id")

    new = set(api_ids(api_url, ALICE)) - before
    assert new == {shown}, "the id the page shows is the job the API made"
    job = api_get(api_url, f"/jobs/{shown}", ALICE).json()
    assert job["name"] == "demo" and job["progress"]["steps"] == WATCH_STEPS

    d.find_element("id", "submitted-link").click()
    wait_js(d, f"return document.body.dataset.jobId === '{shown}'", 10, "the job's page")
    assert text(d, "#job-id") == shown
    wait_js(
        d,
        "return document.querySelector('#job-status').textContent === 'running'",
        60,
        "the job running",
    )
    values: list[float] = []
    texts: list[str] = []
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        value, status, line = js(
            d,
            "return [document.querySelector('#progress').value, "
            "document.querySelector('#job-status').textContent, "
            "document.querySelector('#progress-text').textContent]",
        )
        if status != "running":
            break
        if not values or value != values[-1]:
            values.append(float(value))
            texts.append(line)
        if len([v for v in values if v > 0]) >= 3:
            break
        time.sleep(0.1)
    moving = [v for v in values if v > 0]
    assert len(moving) >= 2, f"the bar should move while the job runs: {values}"
    assert moving == sorted(moving) and moving[-1] > moving[0]
    assert any("MLUPS" in t and "L/W" in t and "left" in t for t in texts), texts
    shoot(d, tmp_path / "job-running.png")

    plot = "img[data-plot=velocity_profile]"
    wait_js(
        d,
        f"const i = document.querySelector('{plot}'); "
        "return i && !i.hidden && i.complete && i.naturalWidth > 0",
        60,
        "the plot",
    )
    wait_js(
        d,
        "return document.querySelector('#job-status').textContent === 'completed'",
        60,
        "the job completed on the page",
    )
    assert wait_api_status(api_url, shown, ALICE, {"completed"}, 10)["result_available"]
    assert js(d, "return document.querySelector('#progress').value") == 1
    wait_js(
        d,
        "const i = document.querySelector('img[data-plot=mean_velocity]'); "
        "return i && i.complete && i.naturalWidth > 0",
        30,
        "the mean velocity plot",
    )
    assert d.find_element("id", "download").is_displayed()
    assert not d.find_element("id", "cancel").is_displayed()
    assert f"steps: {WATCH_STEPS}" in text(d, "#case-yaml")
    assert text(d, "#check-verdict") == "the solver accepts the case"
    wait_js(
        d,
        "return document.querySelector('#log').textContent.includes('completed')",
        10,
        "the log tail",
    )
    time.sleep(0.5)
    shoot(d, tmp_path / "job-completed.png")


def test_cancel_a_second_job(browser: Any, api_url: str, tmp_path: Path) -> None:
    d = browser
    d.set_window_size(400, 900)
    job_id = submit_api(api_url, ALICE, tiny_case(steps=LONG_STEPS, name="web-cancel"))
    d.get(f"{api_url}/ui/jobs/{job_id}")
    use_key(d, ALICE)
    wait_js(
        d,
        "return document.querySelector('#job-status').textContent === 'running' && "
        "document.querySelector('#progress').value > 0",
        60,
        "the job running",
    )
    cancel = d.find_element("id", "cancel")
    assert cancel.is_displayed()
    cancel.click()
    wait_js(
        d,
        "return document.querySelector('#job-status').textContent === 'cancelled'",
        30,
        "the job cancelled on the page",
    )
    assert wait_api_status(api_url, job_id, ALICE, {"cancelled"}, 5)["status"] == "cancelled"
    assert not d.find_element("id", "cancel").is_displayed()
    assert not d.find_element("id", "resume").is_displayed()  # only a stopped job resumes
    assert js(d, "return document.documentElement.scrollWidth") <= 400, "no sideways scrolling"
    shoot(d, tmp_path / "job-cancelled.png")


def test_list_on_a_narrow_screen_and_other_keys(browser: Any, api_url: str, tmp_path: Path) -> None:
    d = browser
    d.set_window_size(400, 900)
    job_id = submit_api(api_url, ALICE, tiny_case(name="web-list"))
    wait_api_status(api_url, job_id, ALICE, {"completed"}, 60)
    d.get(f"{api_url}/ui/")
    use_key(d, ALICE)
    mine = api_ids(api_url, ALICE)
    assert job_id in mine
    wait_until(lambda: row_ids(d) == mine[::-1][:100], 10, what="alice's jobs, newest first")
    assert row_ids(d)[0] == job_id
    assert text(d, "#jobs-count") == f"({len(mine)})"
    row = f"#jobs tr[data-job-id='{job_id}']"
    assert text(d, f"{row} .status") == "completed"
    assert js(d, f'return document.querySelector("{row} progress").value') == 1
    assert js(d, "return document.documentElement.scrollWidth") <= 400, "no sideways scrolling"
    shoot(d, tmp_path / "jobs-narrow.png")

    from selenium.webdriver.support.select import Select

    Select(d.find_element("id", "status-filter")).select_by_value("cancelled")
    cancelled = api_ids(api_url, ALICE, "cancelled")
    wait_until(lambda: row_ids(d) == cancelled[::-1], 10, what="the cancelled jobs only")
    assert job_id not in row_ids(d)
    assert "status=cancelled" in d.current_url
    Select(d.find_element("id", "status-filter")).select_by_value("")

    # Everything came from the service itself: no fonts, scripts or styles from elsewhere.
    origins = js(d, "return performance.getEntriesByType('resource').map(e => e.name)")
    assert origins and all(o.startswith(api_url + "/") for o in origins), origins

    use_key(d, BOB)  # a valid key of someone else
    bobs = api_ids(api_url, BOB)
    wait_until(
        lambda: js(d, "return document.querySelector('#jobs-count').textContent") != "",
        10,
        what="bob's list",
    )
    assert row_ids(d) == bobs[::-1] and not set(row_ids(d)) & set(mine)
    d.get(f"{api_url}/ui/jobs/{job_id}")
    wait_js(
        d,
        "return document.querySelector('#job-status').textContent === 'not found'",
        10,
        "alice's job not found with bob's key",
    )
    assert text(d, "#job-name") == "job" and text(d, "#case-yaml") == ""

    d.get(f"{api_url}/ui/")
    use_key(d, BOGUS)
    wait_js(
        d,
        "return document.querySelector('#notice').textContent.includes('invalid API key')",
        10,
        "the refusal of a wrong key",
    )
    assert row_ids(d) == [] and d.find_element("id", "jobs-empty").is_displayed()
    assert api_get(api_url, "/jobs", BOGUS).status_code == 403
    assert d.find_element("id", "key-form").is_displayed(), "the page asks for another key"
    shoot(d, tmp_path / "jobs-wrong-key.png")
    js(d, "localStorage.removeItem('lbdem.apiKey')")


def test_study_page_shows_members_progress_and_bands(
    browser: Any, api_url: str, tmp_path: Path
) -> None:
    """Issue 23: a study's page lists every member with its state and a link to its job, fills
    its progress bar as they run, and draws C, C_sigma and S of the aggregate (GET
    /studies/{id}/plots) once they complete."""
    particles = {
        "volume_fraction": 0.1, "density": 1000.0, "seed": 1,
        "psd": {"type": "bidisperse", "small_radius": 0.8e-6, "large_radius": 1.2e-6,
                "small_number_fraction": 0.6},
        "contact": {"young_modulus": 1.0e7, "restitution": 0.8, "friction": 0.5},
        "hydrodynamic_radius": "contact",  # a_min / dx = 2, below the fitted radius's 2.5
    }  # fmt: skip
    base = suspension_channel("ui-study", particles, steps=300, profile_interval=100)
    spec = {"name": "ui-sweep", "base": base, "seeds": 2, "ranks": 1,
            "axes": [{"key": "fluid.pressure_gradient", "values": [2.0e6, 3.0e6]}]}  # fmt: skip
    headers = {"X-API-Key": ALICE}
    r = httpx.post(f"{api_url}/studies", json=spec, headers=headers, timeout=60)
    assert r.status_code == 201, r.text
    study = r.json()
    d = browser
    d.get(f"{api_url}/ui/submit")  # a page that asks nothing before a key is given
    use_key(d, ALICE)
    d.get(f"{api_url}/ui/studies/{study['id']}")
    wait_js(
        d,
        "const s = [...document.querySelectorAll('#members tr td:nth-child(3)')]"
        ".map((t) => t.textContent); return s.length === 4 && s.every((x) => x === 'completed')",
        180,
        "every member completed on the page",
    )
    links = js(d, "return [...document.querySelectorAll('#members a')].map((a) => a.href)")
    assert sorted(links) == sorted(f"{api_url}/ui/jobs/{m['job_id']}" for m in study["members"])
    assert js(d, "return document.querySelector('#progress').value") == 1
    assert text(d, "#study-status") == "completed" and "4 completed" in text(d, "#study-counts")
    for name in ("C", "C_sigma", "S"):
        wait_js(
            d,
            f"const i = document.querySelector('img[data-plot={name}]');"
            "return i && !i.hidden && i.complete && i.naturalWidth > 0",
            60,
            f"the study's {name} plot",
        )
    shoot(d, tmp_path / "study.png")
    # The member's job page links back to its study.
    d.find_element("css selector", "#members a").click()
    wait_js(d, "return !!document.querySelector('#study-link')", 20, "the job's study link")
    assert js(d, "return document.querySelector('#study-link').href").endswith(study["id"])
    for m in study["members"]:  # other tests count this key's jobs
        assert httpx.delete(f"{api_url}/jobs/{m['job_id']}", headers=headers).status_code == 204
