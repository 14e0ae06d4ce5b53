"""Screenshots of rerun recordings as a person opens them: rerun's web viewer (from the pinned
rerun-sdk) served on 127.0.0.1, opened in headless Chromium (software GL through SwiftShader),
captured over the DevTools protocol once the viewer has loaded. Used for docs/images/.

    pip install rerun-sdk==0.36.3 websocket-client   # and Debian's chromium
    python scripts/screenshot-rrd.py OUT.png RECORDING.rrd [--wait 60]

Each file opens in the layout (blueprint) it carries. Nothing leaves the machine: the viewer,
its data server and the browser all use the loopback interface.
"""

import argparse
import base64
import json
import os
import signal
import subprocess
import sys
import time
import urllib.request

import websocket

VIEWER, DATA, DEVTOOLS = 9090, 9876, 9222


def wait_for(url: str, seconds: float) -> None:
    end = time.time() + seconds
    while True:
        try:
            urllib.request.urlopen(url, timeout=2)
            return
        except OSError:
            if time.time() > end:
                raise
            time.sleep(0.5)


def capture(page_url: str, out: str, wait: float) -> None:
    tabs = json.load(urllib.request.urlopen(f"http://127.0.0.1:{DEVTOOLS}/json"))
    page = next(t for t in tabs if t.get("type") == "page")
    ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=120)
    ids = iter(range(1, 1 << 30))

    def call(method: str, **params):
        n = next(ids)
        ws.send(json.dumps({"id": n, "method": method, "params": params}))
        while True:
            reply = json.loads(ws.recv())
            if reply.get("id") == n:
                return reply

    call("Page.navigate", url=page_url)
    time.sleep(wait)
    shot = call("Page.captureScreenshot", format="png")
    with open(out, "wb") as f:
        f.write(base64.b64decode(shot["result"]["data"]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out")
    ap.add_argument("rrd")
    ap.add_argument("--wait", type=float, default=60.0, help="seconds for the viewer to load")
    ap.add_argument("--size", default="1600,1000")
    a = ap.parse_args()
    if not os.path.isfile(a.rrd):
        sys.exit(f"error: {a.rrd}: no such recording")
    viewer = subprocess.Popen(
        [sys.executable, "-m", "rerun", "--serve-web", "--bind", "127.0.0.1",
         "--web-viewer-port", str(VIEWER), "--port", str(DATA), a.rrd],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )
    browser = subprocess.Popen(
        ["chromium", "--headless=new", "--no-sandbox", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", f"--window-size={a.size}",
         f"--remote-debugging-port={DEVTOOLS}", "--remote-allow-origins=*", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )
    try:
        wait_for(f"http://127.0.0.1:{VIEWER}", 60)
        wait_for(f"http://127.0.0.1:{DEVTOOLS}/json", 60)
        data = f"rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{DATA}%2Fproxy"
        capture(f"http://127.0.0.1:{VIEWER}/?url={data}", a.out, a.wait)
    finally:
        # Each started a process group (the rerun CLI runs its viewer as a child; Chromium its
        # renderers): end the whole group so the next screenshot gets a fresh viewer.
        for p in (browser, viewer):
            os.killpg(p.pid, signal.SIGTERM)
            p.wait(timeout=30)
    print(a.out)


if __name__ == "__main__":
    main()
