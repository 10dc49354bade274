"""A picture of a recording as rerun's viewer opens it, made without a display.

rerun serves the recording and its web viewer on loopback (`rerun --serve-web`); headless
Chromium (software WebGL: SwiftShader) opens the viewer, waits `--wait-s` for it to load
and play, and saves a screenshot through the DevTools protocol. Needs `chromium` on PATH
(Debian: `apt-get install chromium`); reports and exits 1 without it.

    .venv/bin/python bench/replay_screenshot.py run.rrd docs/images/replay.png [--wait-s 45]
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

VIEWER_PORT, RELAY_PORT, DEVTOOLS_PORT = 9090, 9876, 9222
WIDTH, HEIGHT = 1600, 900


def _wait_for(url: str, within_s: float) -> bytes:
    deadline = time.monotonic() + within_s
    while True:
        try:
            return urllib.request.urlopen(url, timeout=1).read()
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


async def _screenshot(page_ws: str, url: str, wait_s: float) -> bytes:
    import websockets

    async with websockets.connect(page_ws, max_size=None) as ws:
        calls = 0

        async def call(method: str, **params):
            nonlocal calls
            calls += 1
            await ws.send(json.dumps({"id": calls, "method": method, "params": params}))
            while True:
                reply = json.loads(await ws.recv())
                if reply.get("id") == calls:
                    return reply

        await call("Page.enable")
        await call(
            "Emulation.setDeviceMetricsOverride",
            width=WIDTH,
            height=HEIGHT,
            deviceScaleFactor=1,
            mobile=False,
        )
        await call("Page.navigate", url=url)
        await asyncio.sleep(wait_s)
        shot = await call("Page.captureScreenshot", format="png")
        return base64.b64decode(shot["result"]["data"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recording")
    parser.add_argument("picture")
    parser.add_argument("--wait-s", type=float, default=45.0)
    args = parser.parse_args(argv)
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    rerun = Path(sys.executable).with_name("rerun")
    if browser is None or not rerun.exists():
        print("error: needs chromium on PATH and rerun next to this Python", file=sys.stderr)
        return 1
    server = subprocess.Popen(  # the entry script runs rerun's binary as its child:
        [rerun, "--serve-web", "--web-viewer-port", str(VIEWER_PORT), args.recording],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # a group of its own, ended whole below
    )
    chrome = subprocess.Popen(
        [
            browser,
            "--headless=new",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            f"--window-size={WIDTH},{HEIGHT}",
            f"--remote-debugging-port={DEVTOOLS_PORT}",
            "about:blank",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        _wait_for(f"http://127.0.0.1:{VIEWER_PORT}/", 30)
        pages = json.loads(_wait_for(f"http://127.0.0.1:{DEVTOOLS_PORT}/json", 30))
        page_ws = next(p["webSocketDebuggerUrl"] for p in pages if p["type"] == "page")
        relay = f"rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{RELAY_PORT}%2Frelay"
        url = f"http://127.0.0.1:{VIEWER_PORT}/?url={relay}&renderer=webgl"
        Path(args.picture).write_bytes(asyncio.run(_screenshot(page_ws, url, args.wait_s)))
    finally:
        chrome.terminate()
        os.killpg(server.pid, signal.SIGTERM)
        for process, stop in ((chrome, chrome.kill), (server, lambda: os.killpg(server.pid, 9))):
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                stop()
                process.wait()
    print(f"picture written to {args.picture}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
