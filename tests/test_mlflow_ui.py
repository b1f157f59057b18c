"""The MLflow UI as a user opens it: `mlflow server` on 127.0.0.1 over a smoke study's store, driven in headless
Chromium (Debian's chromium and chromium-driver, through selenium): the study's child runs are listed with
their x00... columns, and the compare view of two runs shows both runs' training curves. Screenshots are
kept in pytest's tmp dir (`mlflow_runs.png`, `mlflow_curves.png`); README's is docs/results/mlflow_runs.png."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
TINY_STUDY = ["experiment=smoke", "optimizer.stages=[{name: sobol, kind: sobol, budget: 3}]", "evaluation.seeds=2", "evaluation.epochs=[3,3]",
              "evaluation.keep=[1,1]", "evaluation.ranking_episodes=8", "evaluation.final_episodes=16", "evaluation.log_every=1",
              "ppo.envs_per_seed=32", "ppo.minibatch_size=128", "ppo.hidden=[16,16]"]

pytestmark = pytest.mark.skipif(CHROMIUM is None or DRIVER is None,
                                reason="needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_http(url: str, server: subprocess.Popen, timeout_s: float) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if server.poll() is not None:
            raise AssertionError(f"mlflow server exited with {server.returncode}")
        try:
            with urllib.request.urlopen(url, timeout=5) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(1)
    raise AssertionError(f"mlflow server did not answer {url} within {timeout_s} s")


def _browser():
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1900,1000", "--force-device-scale-factor=1",
              "--disable-dev-shm-usage", "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync"):
        opts.add_argument(a)
    opts.binary_location = CHROMIUM
    return webdriver.Chrome(service=Service(DRIVER), options=opts)


def _wait(driver, test, timeout_s: float = 60, what: str = ""):
    from selenium.common.exceptions import NoSuchElementException, StaleElementReferenceException
    from selenium.webdriver.support.ui import WebDriverWait

    # the page re-renders while it loads: an element found a moment ago may be gone; try again
    return WebDriverWait(driver, timeout_s, poll_frequency=0.5, ignored_exceptions=(NoSuchElementException, StaleElementReferenceException)
                         ).until(lambda d: test(d), message=what)


def _texts(driver, css: str) -> list[str]:
    """The text of every element matching `css`, read in one step (the grid re-renders between steps)."""
    return driver.execute_script("return [...document.querySelectorAll(arguments[0])].map(e => e.innerText.trim())", css)


def drive_the_ui(base: str, exp_id: str, trial_names: list, x00: float, two_ids: list, two_names: list, out: Path):
    """What a user does in the UI; returns the screenshots (runs table, curves)."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    driver = _browser()
    try:
        driver.get(f"{base}/#/experiments/{exp_id}/runs")
        body = lambda d: d.find_element(By.TAG_NAME, "body").text
        parent_link = "//a[normalize-space()='smoke']"
        _wait(driver, lambda d: d.find_elements(By.XPATH, parent_link) and "matching runs" in body(d), what="the runs table")
        for close in driver.find_elements(By.XPATH, "//button[@data-component-id='mlflow.assistant.chat_panel.close']"):
            close.click()  # the assistant's side panel: room for the table
        # the study's parent run opens onto its children
        parent = driver.find_element(By.XPATH, parent_link)
        parent.find_element(By.XPATH, "./ancestor::div[.//button][1]").find_element(By.TAG_NAME, "button").click()
        _wait(driver, lambda d: all(n in body(d) for n in trial_names) and "reference-planar" in body(d), what="the child runs")
        # ξ's components as columns: picked in the Columns dialog as a user picks them
        driver.find_element(By.XPATH, "//button[normalize-space()='Columns']").click()
        search = _wait(driver, lambda d: d.find_element(By.XPATH, "//input[@placeholder='Search columns']"), what="the column search")
        for key in ("x00", "x01", "task_performance"):
            search.send_keys(Keys.CONTROL, "a")
            search.send_keys(key)
            node = f"//*[@data-testid='column-selector-panel']//span[contains(@class, 'tree-title')][normalize-space()='{key}']"
            title = _wait(driver, lambda d, node=node: d.find_elements(By.XPATH, node), what=f"{key} in the column selector")[0]
            title.find_element(By.XPATH, "./ancestor::div[contains(@class, 'treenode')][1]//span[contains(@class, 'tree-checkbox')]").click()
        search.send_keys(Keys.ESCAPE)
        # the grid draws only the columns in view: scroll to its right end, where the chosen parameters are
        driver.execute_script("for (const e of document.querySelectorAll('.ag-body-horizontal-scroll-viewport')) e.scrollLeft = e.scrollWidth")
        headers = lambda d: _texts(d, "[role=columnheader]")
        _wait(driver, lambda d: {"x00", "x01", "task_performance"} <= set(headers(d)), what="the x00, x01 and task_performance columns")
        cells = lambda d: _texts(d, "[role=gridcell]")
        _wait(driver, lambda d: any(c.startswith(f"{x00:g}"[:6]) for c in cells(d)), what=f"a trial's x00 value {x00}")
        shot = out / "mlflow_runs.png"
        driver.save_screenshot(str(shot))
        # the compare view of two runs: both runs with their parameters, and a curve of each
        ids, exps = json.dumps(two_ids), json.dumps([exp_id])
        driver.get(f"{base}/#/compare-runs?runs={ids}&experiments={exps}")
        _wait(driver, lambda d: all(n in body(d) for n in two_names) and "x00" in body(d) and "Parallel Coordinates Plot" in body(d),
              what="the compare page with both runs, their parameters (x00) and plots")
        key = urllib.parse.quote(json.dumps("curve.reward"))  # the route the UI's own metric links take
        driver.get(f"{base}/#/metric?runs={ids}&metric={key}&experiments={exps}&plot_metric_keys={urllib.parse.quote(json.dumps(['curve.reward']))}"
                   "&plot_layout={}&x_axis=step&y_axis_scale=linear&line_smoothness=1&show_point=false&deselected_curves=[]&last_linear_y_axis_range=[]")
        traces = lambda d: d.find_elements(By.CSS_SELECTOR, ".js-plotly-plot .scatterlayer .trace")
        _wait(driver, lambda d: len(traces(d)) >= 2, what="two curve.reward traces")
        for t in traces(driver)[:2]:  # each trace is a drawn line, not an empty one
            assert t.find_element(By.CSS_SELECTOR, "path.js-line").get_attribute("d").count("L") >= 3
        curves = out / "mlflow_curves.png"
        driver.save_screenshot(str(curves))
        return shot, curves
    finally:
        driver.quit()


@pytest.mark.slow  # about 2 minutes on 2 cores: the study, the server's start, the browser
@pytest.mark.timeout(900)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_the_mlflow_ui_lists_the_child_runs_with_xi_columns_and_compares_their_curves(tmp_path):
    store = f"sqlite:///{tmp_path}/mlflow.db"
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.optimize", *TINY_STUDY, f"optimizer.storage=sqlite:///{tmp_path}/study.db",
                        f"tracking.tracking_uri={store}", f"tracking.artifact_root={tmp_path}/art", "tracking.experiment=smoke-ui",
                        f"hydra.run.dir={tmp_path}/run"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    import mlflow

    mlflow.set_tracking_uri(store)
    runs = mlflow.search_runs(experiment_names=["smoke-ui"])
    exp_id = runs.experiment_id.iloc[0]
    trials = runs[runs["params.stage"] == "sobol"]
    curved = runs[runs["metrics.curve.reward"].notna()]  # the feasible trials and the reference design
    assert len(trials) == 3 and len(curved) >= 2 and (runs["params.stage"] == "reference").sum() == 1
    port = _free_port()
    server = subprocess.Popen([sys.executable, "-m", "mlflow", "server", "--backend-store-uri", store, "--host", "127.0.0.1",
                               "--port", str(port), "--workers", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        base = f"http://127.0.0.1:{port}"
        _wait_http(f"{base}/health", server, 180)
        shot, _ = drive_the_ui(base, exp_id, list(trials["tags.mlflow.runName"]), float(trials["params.x00"].iloc[0]),
                               list(curved.run_id[:2]), list(curved["tags.mlflow.runName"][:2]), tmp_path)
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=60)
    from PIL import Image

    with Image.open(shot) as im:
        lo, hi = im.convert("L").getextrema()
        assert im.size[0] == 1900 and hi - lo > 100  # rendered, not blank
    if os.environ.get("HEXDESIGN_KEEP_SCREENSHOT"):  # the README's screenshot: HEXDESIGN_KEEP_SCREENSHOT=docs/results/mlflow_runs.png
        shutil.copy(shot, Path(os.environ["HEXDESIGN_KEEP_SCREENSHOT"]))
