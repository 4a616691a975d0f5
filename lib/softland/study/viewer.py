"""Serve a recording in rerun's web viewer and screenshot it with headless Chromium.

``python -m softland.study.viewer [recording.rrd] [-o figures/viewer.png]`` (the nox
session ``viewer``). Both servers of ``rerun --serve-web`` (the web viewer over HTTP and
the gRPC server holding the recording) listen on 127.0.0.1 only, on free ports. Chromium
(Debian's ``chromium``) runs headless with software rendering (SwiftShader) and is driven
over the DevTools protocol on a pipe (``--remote-debugging-pipe``: no port, no
third-party client), because the viewer is a WebAssembly app that draws only after it
has compiled and loaded the data, which ``chromium --screenshot`` does not wait for.
Every process started here is stopped on the way out, also on error.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import fcntl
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


class _DevTools:
    """The DevTools protocol over Chromium's pipe: NUL-terminated JSON messages."""

    def __init__(self, write_fd: int, read_fd: int) -> None:
        self._w, self._r = write_fd, read_fd
        self._buf = b""
        self._id = 0

    def call(self, method: str, session: str | None = None, **params) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        while True:  # events arrive in between; the reply carries our id
            reply = self._next()
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def _next(self) -> dict:
        while b"\0" not in self._buf:
            data = os.read(self._r, 1 << 16)
            if not data:
                raise RuntimeError("chromium closed the DevTools pipe")
            self._buf += data
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)


def _find_chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if found := shutil.which(name):
            return found
    raise FileNotFoundError("no chromium on PATH (Debian: apt-get install -y chromium)")


# Put the pipe ends given as argv[1:3] on fds 3 and 4, then become the command argv[3:]
# (dash, Debian's sh, cannot redirect from fds above 9).
_EXEC_ON_FDS_3_4 = """import os, sys
r, w = int(sys.argv[1]), int(sys.argv[2])
os.dup2(r, 3); os.dup2(w, 4); os.close(r); os.close(w)
os.execv(sys.argv[3], sys.argv[3:])"""


# True once the viewer's canvas is up and its loading screen gone.
_READY_JS = """(() => {
  const c = document.querySelector('canvas');
  const busy = [...document.querySelectorAll('body *')].some(e =>
      e.offsetParent !== null && e.children.length == 0 && /Loading/.test(e.textContent || ''));
  return !!c && c.width > 0 && !busy;
})()"""


class Page:
    """A page of headless Chromium, driven over the DevTools pipe."""

    def __init__(self, cdp: _DevTools, session: str) -> None:
        self._cdp, self._session = cdp, session

    def call(self, method: str, **params) -> dict:
        return self._cdp.call(method, self._session, **params)

    def evaluate(self, expression: str):
        return self.call("Runtime.evaluate", expression=expression,
                         returnByValue=True)["result"].get("value")

    def wait_ready(self, timeout: float = 180.0) -> None:
        """Wait until the viewer's canvas is up and no loading screen is shown."""
        deadline = time.monotonic() + timeout
        while not self.evaluate(_READY_JS):
            if time.monotonic() > deadline:
                raise TimeoutError(f"the viewer did not start in {timeout} s")
            time.sleep(0.5)

    def wait_still(self, poll_s: float = 5.0, timeout: float = 600.0) -> None:
        """Wait until the views stop changing: the recording is loaded and drawn.

        The viewer streams the recording in and redraws as it arrives; there is no DOM
        to ask (it draws into one canvas), so compare captures of the whole page: while
        data arrives, the top bar also shows a latency that changes from look to look.
        """
        clip = {"x": 0, "y": 0, "width": WINDOW[0], "height": WINDOW[1], "scale": 0.5}
        deadline, last = time.monotonic() + timeout, None
        while True:
            time.sleep(poll_s)
            now = self.call("Page.captureScreenshot", format="png", clip=clip)["data"]
            if now == last:
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f"the viewer was still drawing after {timeout} s")
            last = now

    def capture(self, out: Path) -> Path:
        """Save a PNG of the page to ``out``."""
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        png = self.call("Page.captureScreenshot", format="png")["data"]
        out.write_bytes(base64.b64decode(png))
        return out


@contextlib.contextmanager
def chromium(url: str) -> Iterator[Page]:
    """Open ``url`` in headless Chromium (a fresh profile); stop it on the way out."""
    to_chrome_r, to_chrome_w = os.pipe()
    from_chrome_r, from_chrome_w = os.pipe()
    with tempfile.TemporaryDirectory(prefix="softland-chromium-") as profile:
        cmd = [_find_chromium(), *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
               f"--window-size={WINDOW[0]},{WINDOW[1]}", "--remote-debugging-pipe",
               "about:blank"]
        # --remote-debugging-pipe reads fd 3 and writes fd 4 of the child; the pipe ends
        # are first moved above 9 so that the redirections cannot overwrite each other.
        r, w = (fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (to_chrome_r, from_chrome_w))
        for fd in (to_chrome_r, from_chrome_w):
            os.close(fd)
        log = tempfile.TemporaryFile()
        proc = subprocess.Popen([sys.executable, "-c", _EXEC_ON_FDS_3_4, str(r), str(w), *cmd],
                                start_new_session=True,
                                pass_fds=(r, w), stdin=subprocess.DEVNULL, stdout=log,
                                stderr=subprocess.STDOUT)
        os.close(r)
        os.close(w)
        try:
            cdp = _DevTools(to_chrome_w, from_chrome_r)
            target = cdp.call("Target.createTarget", url="about:blank")["targetId"]
            page = Page(cdp, cdp.call("Target.attachToTarget", targetId=target,
                                      flatten=True)["sessionId"])
            page.call("Emulation.setDeviceMetricsOverride", width=WINDOW[0],
                      height=WINDOW[1], deviceScaleFactor=1, mobile=False)
            # The viewer's own (dark) theme, which the recording's colours are chosen for;
            # headless Chromium would otherwise ask for the light one.
            page.call("Emulation.setEmulatedMedia",
                      features=[{"name": "prefers-color-scheme", "value": "dark"}])
            page.call("Emulation.setFocusEmulationEnabled", enabled=True)
            page.call("Page.enable")
            page.call("Page.bringToFront")
            page.call("Page.navigate", url=url)
            yield page
            with contextlib.suppress(RuntimeError, OSError):
                cdp.call("Browser.close")
        except BaseException:
            _print_tail(log)
            raise
        finally:
            _stop(proc)
            log.close()
            os.close(to_chrome_w)
            os.close(from_chrome_r)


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
    and trial count), so the file equals the one ``nox -s figures`` writes, without
    touching ``figures/data``.
    """
    from softland.invariance import phase_plane
    from softland.study.case_study import CaseStudy
    from softland.study.cases import selected
    from softland.study.design import load_design
    from softland.study.montecarlo import run
    from softland.study.recording import write_recording

    case, design = CaseStudy(), load_design(paths.DESIGN)
    runs = run(design, case)
    write_recording(path, runs, *phase_plane(design.X_rci, design.C),
                    selected=selected("baseline").fig3_trial(runs))
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recording", nargs="?", type=Path, default=paths.RECORDING)
    parser.add_argument("-o", "--output", type=Path, default=paths.figure("viewer"))
    parser.add_argument("--settle", type=float, default=8.0,
                        help="seconds between two looks at the loading viewer")
    parser.add_argument("--make", action="store_true",
                        help="(re)write the recording first (the Monte Carlo, about a minute)")
    args = parser.parse_args(argv)
    if args.make or not args.recording.exists():
        print(f"writing {make_recording(args.recording)}")
    with serve(args.recording) as url:
        print(f"serving {args.recording} at {url}")
        print(f"wrote {screenshot(url, args.output, settle_s=args.settle)}")


if __name__ == "__main__":
    main()
