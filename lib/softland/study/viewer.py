"""Serve a recording in rerun's web viewer and screenshot it with headless Chromium.

``python -m softland.study viewer [recording.rrd] [-o figures/viewer.png]`` (the nox
session ``viewer``). Both servers of ``rerun --serve-web`` (the web viewer over HTTP and
the gRPC server holding the recording) listen on 127.0.0.1 only, on free ports. Chromium
(Debian's ``chromium``) runs headless with software rendering (SwiftShader), driven by
Selenium through Debian's ``chromedriver`` (which listens on 127.0.0.1), because the
viewer is a WebAssembly app that draws only after it has compiled and loaded the data,
which ``chromium --screenshot`` does not wait for.
Every process started here is stopped on the way out, also on error.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from collections.abc import Iterator
from pathlib import Path

from softland.study import paths

HOST = "127.0.0.1"
WINDOW = (1600, 1000)
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-dev-shm-usage", "--hide-scrollbars", "--mute-audio",
    # The viewer ingests the stream on its animation frames: keep them running.
    "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
    "--disable-backgrounding-occluded-windows",
    # The viewer needs WebGL2 (or WebGPU): ANGLE on SwiftShader, the CPU renderer.
    "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    """Stop a process started here in its own session, with its children (its group)."""
    if proc.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def _rerun_binary() -> str:
    """The viewer binary of the installed rerun-sdk.

    ``python -m rerun`` is a wrapper that runs it as a child: run it directly, so that
    stopping the process stops the servers.
    """
    import rerun_cli

    binary = Path(rerun_cli.__file__).with_name("rerun")
    if not binary.exists():
        raise FileNotFoundError(f"no rerun binary at {binary}")
    return str(binary)


def _wait_http(url: str, proc: subprocess.Popen, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while True:
        if proc.poll() is not None:
            raise RuntimeError(f"rerun exited with {proc.returncode} before serving {url}")
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except OSError:
            if time.monotonic() > deadline:
                raise TimeoutError(f"{url} did not answer in {timeout} s") from None
            time.sleep(0.2)


@contextlib.contextmanager
def serve(recording: Path, timeout: float = 60.0) -> Iterator[str]:
    """Serve ``recording`` with ``rerun --serve-web`` on 127.0.0.1; yield the viewer's URL."""
    web, grpc = _free_port(), _free_port()
    cmd = [_rerun_binary(), "--serve-web", "--bind", HOST,
           "--web-viewer-port", str(web), "--port", str(grpc), str(recording)]
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        _wait_http(f"http://{HOST}:{web}/", proc, timeout)
        proxy = urllib.parse.quote(f"rerun+http://{HOST}:{grpc}/proxy", safe="")
        yield f"http://{HOST}:{web}/?url={proxy}"
    except BaseException:
        _print_tail(log)
        raise
    finally:
        _stop(proc)
        log.close()


def _print_tail(log) -> None:
    """The last lines a failed child process wrote, to stderr (why it failed)."""
    log.seek(0)
    sys.stderr.write(log.read().decode(errors="replace")[-4000:])


def _find(names: tuple[str, ...], what: str) -> str:
    for name in names:
        if found := shutil.which(name):
            return found
    raise FileNotFoundError(f"no {what} on PATH (Debian: apt-get install -y chromium "
                            "chromium-driver)")


# True once the viewer's canvas is up and its loading screen gone.
_READY_JS = """return (() => {
  const c = document.querySelector('canvas');
  const busy = [...document.querySelectorAll('body *')].some(e =>
      e.offsetParent !== null && e.children.length == 0 && /Loading/.test(e.textContent || ''));
  return !!c && c.width > 0 && !busy;
})()"""


class Page:
    """A page of headless Chromium, driven by Selenium's WebDriver (Debian's chromedriver)."""

    def __init__(self, driver) -> None:
        self.driver = driver

    def wait_ready(self, timeout: float = 180.0) -> None:
        """Wait until the viewer's canvas is up and no loading screen is shown."""
        from selenium.common.exceptions import TimeoutException
        from selenium.webdriver.support.ui import WebDriverWait

        try:
            WebDriverWait(self.driver, timeout, poll_frequency=0.5).until(
                lambda d: d.execute_script(_READY_JS))
        except TimeoutException as err:
            raise TimeoutError(f"the viewer did not start in {timeout} s") from err

    def _capture(self, scale: float = 1.0) -> str:
        clip = {"x": 0, "y": 0, "width": WINDOW[0], "height": WINDOW[1], "scale": scale}
        return self.driver.execute_cdp_cmd("Page.captureScreenshot",
                                           {"format": "png", "clip": clip})["data"]

    def wait_still(self, poll_s: float = 5.0, timeout: float = 600.0) -> None:
        """Wait until the views stop changing: the recording is loaded and drawn.

        The viewer streams the recording in and redraws as it arrives; there is no DOM
        to ask (it draws into one canvas), so compare captures of the whole page: while
        data arrives, the top bar also shows a latency that changes from look to look.
        """
        deadline, last = time.monotonic() + timeout, None
        while True:
            time.sleep(poll_s)
            now = self._capture(0.5)
            if now == last:
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f"the viewer was still drawing after {timeout} s")
            last = now

    def capture(self, out: Path) -> Path:
        """Save a PNG of the page to ``out``."""
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(base64.b64decode(self._capture()))
        return out


@contextlib.contextmanager
def chromium(url: str) -> Iterator[Page]:
    """Open ``url`` in headless Chromium (a fresh profile); stop it on the way out.

    Selenium starts Debian's ``chromedriver`` (on a local port it chooses) with the
    browser given explicitly, so Selenium Manager downloads nothing; ``quit`` stops both.
    """
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = _find(("chromium", "chromium-browser"), "chromium")
    for flag in (*CHROMIUM_FLAGS, f"--window-size={WINDOW[0]},{WINDOW[1]}"):
        options.add_argument(flag)
    with tempfile.TemporaryDirectory(prefix="softland-chromium-") as profile:
        options.add_argument(f"--user-data-dir={profile}")
        service = Service(executable_path=_find(("chromedriver",), "chromedriver"))
        driver = webdriver.Chrome(options=options, service=service)
        try:
            driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
                "width": WINDOW[0], "height": WINDOW[1], "deviceScaleFactor": 1,
                "mobile": False})
            # The viewer's own (dark) theme, which the recording's colours are chosen for;
            # headless Chromium would otherwise ask for the light one.
            driver.execute_cdp_cmd("Emulation.setEmulatedMedia", {
                "features": [{"name": "prefers-color-scheme", "value": "dark"}]})
            driver.execute_cdp_cmd("Emulation.setFocusEmulationEnabled", {"enabled": True})
            driver.get(url)
            yield Page(driver)
        finally:
            driver.quit()


def screenshot(url: str, out: Path, settle_s: float = 8.0) -> Path:
    """Open ``url`` in headless Chromium and save a PNG of the page to ``out``.

    Parameters
    ----------
    url
        The page (the web viewer with its ``?url=`` of the recording).
    out
        The PNG written.
    settle_s
        Seconds between two looks at the page while the viewer loads the recording;
        the screenshot is taken once two looks in a row agree.
    """
    with chromium(url) as page:
        page.wait_ready()
        page.wait_still(poll_s=settle_s)
        return page.capture(out)


def make_recording(path: Path = paths.RECORDING) -> Path:
    """Write the recording of the fixed-realization Monte Carlo to ``path``, and nothing else.

    The trials are those of the figures pipeline (the committed design, the ledger's seed
    and trial count) and the worst case is the committed ``worst_case.json`` replayed, so
    the file equals the one ``nox -s figures`` writes, without touching ``figures/data``.
    """
    from softland.study.case_study import CaseStudy
    from softland.study.cases import selected
    from softland.study.design import load_design
    from softland.study.montecarlo import run
    from softland.study.pipeline import record

    case, design = CaseStudy(), load_design(paths.DESIGN)
    runs = run(design, case)
    wc_path = paths.DATA / "worst_case.json"
    wc = json.loads(wc_path.read_text()) if wc_path.exists() else None
    record(path, design, case, runs, wc, selected("baseline").fig3_trial(runs))
    return path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m softland.study viewer``."""
    parser.add_argument("recording", nargs="?", type=Path, default=paths.RECORDING)
    parser.add_argument("-o", "--output", type=Path, default=paths.figure("viewer"))
    parser.add_argument("--settle", type=float, default=8.0,
                        help="seconds between two looks at the loading viewer")
    parser.add_argument("--make", action="store_true",
                        help="(re)write the recording first (the Monte Carlo, about a minute)")


def command(args: argparse.Namespace) -> None:
    """``python -m softland.study viewer``: what the module docstring describes."""
    if args.make or not args.recording.exists():
        print(f"writing {make_recording(args.recording)}")
    with serve(args.recording) as url:
        print(f"serving {args.recording} at {url}")
        print(f"wrote {screenshot(url, args.output, settle_s=args.settle)}")
