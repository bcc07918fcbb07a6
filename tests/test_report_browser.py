"""The study report in a real browser: headless Chromium, driven through its DevTools protocol.

Source: the robustness issue (the report in a browser, after a review of the HTML report
that found the metrics table wider than the page). The report of a study of all eight
designs of designs/jiang2019 (the demo study's, on a short horizon) is opened at 1280 px and
at a narrow 800 px; at each width: no console error, no JavaScript exception and no failed
resource, every figure decoded (``naturalWidth > 0``), and nothing wider than the page
(``document.documentElement.scrollWidth <= window.innerWidth``: no horizontal scroll bar;
a wide table scrolls inside its own box). Skipped, with the reason, when no ``chromium``
is installed (Debian package ``chromium``; .ci/run installs it when it can).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest
import websocket  # websocket-client, a test dependency (pyproject.toml): missing, it fails
import yaml

from workbench.report import html as report_html

from tests.test_study import DESIGNS, ROOT
from workbench.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (Debian package 'chromium')")

#: What the page reports at one width (evaluated in the page, returned by value).
PROBE = """(() => {
  const imgs = Array.from(document.images);
  const wide = Array.from(document.querySelectorAll('body *'))
    .filter(e => e.getBoundingClientRect().right > window.innerWidth + 0.5
                 && !e.closest('.scroll'))
    .slice(0, 5).map(e => e.tagName + (e.id ? '#' + e.id : ''));
  return {
    images: imgs.length,
    undecoded: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt),
    scrollWidth: document.documentElement.scrollWidth,
    innerWidth: window.innerWidth,
    wide: wide,
  };
})()"""


class DevTools:
    """A minimal client of the Chrome DevTools protocol on one page target."""

    def __init__(self, ws_url: str):
        self.ws = websocket.create_connection(ws_url, timeout=30, suppress_origin=True)
        self.next_id = 0
        self.events: list[dict] = []

    def send(self, method: str, **params):
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)

    def wait_for(self, method: str, timeout: float = 30.0) -> dict:
        deadline = time.monotonic() + timeout
        for i, msg in enumerate(self.events):
            if msg.get("method") == method:
                return self.events.pop(i)
        while time.monotonic() < deadline:
            msg = json.loads(self.ws.recv())
            if msg.get("method") == method:
                return msg
            self.events.append(msg)
        raise TimeoutError(method)

    def errors(self) -> list[str]:
        """Console errors, exceptions and failed loads seen so far."""
        out = []
        for msg in self.events:
            m, p = msg.get("method"), msg.get("params", {})
            if m == "Runtime.exceptionThrown":
                out.append(f"exception: {p['exceptionDetails'].get('text')}")
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append(f"console.{p['type']}: {[a.get('value') for a in p.get('args', [])]}")
            elif m == "Log.entryAdded" and p["entry"].get("level") == "error":
                out.append(f"log: {p['entry'].get('text')} {p['entry'].get('url', '')}")
            elif m == "Network.loadingFailed":
                out.append(f"load failed: {p.get('errorText')}")
        return out

    def close(self):
        self.ws.close()


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    """Headless Chromium with a DevTools port chosen by itself; stopped by its process id."""
    profile = tmp_path_factory.mktemp("chromium-profile")
    proc = subprocess.Popen(
        [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--disable-extensions", "--remote-debugging-port=0", f"--user-data-dir={profile}", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while not (port_file.is_file() and port_file.read_text().count("\n") >= 1):
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"chromium did not open its DevTools port (exit status {proc.poll()})")
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
            pages = [t for t in json.load(r) if t["type"] == "page"]
        client = DevTools(pages[0]["webSocketDebuggerUrl"])
        for domain in ("Runtime", "Log", "Page", "Network"):
            client.send(f"{domain}.enable")
        yield client
        client.close()
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _probe(browser, page: Path, width: int) -> dict:
    """Open ``page`` at ``width`` px (events cleared first) and return what :data:`PROBE` sees."""
    browser.events.clear()
    browser.send("Emulation.setDeviceMetricsOverride", width=width, height=1000, deviceScaleFactor=1, mobile=False)
    browser.send("Page.navigate", url=page.as_uri())
    browser.wait_for("Page.loadEventFired")
    return browser.send("Runtime.evaluate", expression=PROBE, returnByValue=True, awaitPromise=True)["result"]["value"]


@pytest.fixture(scope="module")
def eight_design_report(tmp_path_factory) -> Path:
    """The report of the demo study's eight designs (designs/jiang2019/study.yaml) on a
    2 s horizon: the widest tables and the most lines per figure the demo has."""
    demo = yaml.safe_load((DESIGNS / "study.yaml").read_text())
    tmp = tmp_path_factory.mktemp("browser_report")
    study = {
        "name": "browser_test",
        "airframe": str(ROOT / "models" / "jiang2019.yaml"),
        "designs": [str((DESIGNS / d).resolve()) for d in demo["designs"]],
        "scenario": {"duration": 2.0, "sample_time": 0.001},
        "published": demo.get("published", {}),
    }
    assert len(study["designs"]) == 8
    path = tmp / "study.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    out = tmp / "out"
    assert main(["compare", str(path), "-o", str(out), "--quiet"]) == 0
    return out / "index.html"


@pytest.mark.slow
@pytest.mark.parametrize("width", [1280, 800])
def test_report_renders_in_chromium(browser, eight_design_report, width):
    got = _probe(browser, eight_design_report, width)
    assert browser.errors() == []
    assert got["innerWidth"] == width
    # one image per figure of the report (workbench.report.html.FIGURES), all decoded
    assert got["images"] == len(report_html.FIGURES) and got["undecoded"] == []
    assert got["scrollWidth"] <= got["innerWidth"], f"the page overflows at {width} px: {got['wide']}"


@pytest.fixture(scope="module")
def identification_report(tmp_path_factory) -> Path:
    """The report of an identification (tests/test_identify.py's doublets, sensor noise, a
    file 20 % off): the widest table (24 parameters, their warnings) and the 12-panel figures."""
    from tests.test_identify import SIGMA, doublets, wrong_airframe
    from workbench.identification.run import IdentificationSettings, identify
    from workbench.identification.simulate import simulated_log
    from workbench.model.airframe import load_airframe
    from workbench.report.identification import write_identification

    af = load_airframe(ROOT / "models" / "jiang2019.yaml")
    t, u = doublets(4.0, amplitude=3.0)
    res = identify([simulated_log(af, t, u, sigma=SIGMA, seed=5)], wrong_airframe(af),
                   IdentificationSettings(validation=0.25, window=1.0))
    assert res.warnings  # the warnings box is part of what must fit
    tmp = tmp_path_factory.mktemp("browser_identification")
    return write_identification(res, tmp / "identified.yaml")["report"]


@pytest.mark.slow
@pytest.mark.parametrize("width", [1280, 800])
def test_identification_report_renders_in_chromium(browser, identification_report, width):
    """The `workbench identify` report at 1280 and 800 px: no console error, exception or
    failed load, every figure decoded, nothing wider than the page."""
    from workbench.report import identification as report_identification

    got = _probe(browser, identification_report, width)
    assert browser.errors() == []
    assert got["images"] == len(report_identification.FIGURES) and got["undecoded"] == []
    assert got["scrollWidth"] <= got["innerWidth"], f"the page overflows at {width} px: {got['wide']}"
