"""The 3-D view's picture: a recording in Rerun's web viewer, in headless
Chromium driven over the DevTools protocol (software WebGL, no GPU).

    python view_screenshot.py RECORDING.rrd OUT.png AT

Serves RECORDING with Rerun's own server (PyPI rerun-sdk), with the
bridge's layout less the plot legends and with the camera placed for
Exp. 2's arm (EyeControls3D), waits for it to load, clicks the
time ruler at AT seconds (the cursor lands within
a second of it: read the time off the picture), and saves the page. Used by
tools/view-screenshot (needs PyPI websocket-client)."""
import base64
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request

import rerun.blueprint as rrb
import rerun.experimental as rx
import websocket

W, H = 1600, 1000


def layout(runs):
    space = ["/scene/**"] + [f"/{r}/{p}/**" for r in runs for p in ("arms", "zones", "tool")]

    def series(name, parts):
        return rrb.TimeSeriesView(name=name, contents=[f"/{r}/{p}/**" for r in runs for p in parts],
                                  plot_legend=rrb.PlotLegend(visible=False))

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="arm, obstacles, zone lines", origin="/", contents=space,
                              eye_controls=rrb.EyeControls3D(position=[2.6, -2.0, 2.1], look_target=[0.8, 0.0, 1.1],
                                                             eye_up=[0, 0, 1])),
            rrb.Vertical(
                series("zone clearance d_m (cm)", ["plots/distance_cm"]),
                series("perturbation: commanded − reference (cm, °)", ["plots/perturbation"]),
                series("joints (°)", ["plots/joints_deg"]),
            ),
            column_shares=[0.62, 0.38],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def devtools(url):
    chrome = subprocess.Popen(
        ["chromium", "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         f"--window-size={W},{H}", "--remote-debugging-port=19222", "--remote-allow-origins=*", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(100):
        try:
            pages = json.load(urllib.request.urlopen("http://127.0.0.1:19222/json"))
            page = next(p for p in pages if p.get("type") == "page")
            break
        except Exception:
            time.sleep(0.1)
    ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=60)
    ids = iter(range(1, 1 << 30))

    def call(method, **params):
        n = next(ids)
        ws.send(json.dumps({"id": n, "method": method, "params": params}))
        while True:
            m = json.loads(ws.recv())
            if m.get("id") == n:
                return m.get("result", {})

    call("Emulation.setDeviceMetricsOverride", width=W, height=H, deviceScaleFactor=1, mobile=False)
    call("Page.navigate", url=url)
    return chrome, call


def span_of(rrd):
    """The recording's length on its `t` timeline (s)."""
    end = 0
    for chunk in rx.RrdReader(rrd).stream():
        batch = chunk.to_record_batch()
        if "t" in batch.schema.names:
            end = max([end] + [v for v in batch.column("t").cast("int64").to_pylist() if v is not None])
    return end / 1e9


def main(rrd, out, at):
    span = span_of(rrd)
    work = tempfile.mkdtemp()
    rbl = os.path.join(work, "layout.rbl")
    layout(["avoidance_off", "avoidance_on"]).save("standoff", rbl)
    server = subprocess.Popen(
        [os.path.join(os.path.dirname(sys.executable), "rerun"), "--serve-web", "--web-viewer-port", "19090",
         "--port", "19876", rrd, rbl],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ, RERUN_ANALYTICS="off"),
        start_new_session=True)
    chrome = None
    try:
        for _ in range(100):
            try:
                urllib.request.urlopen("http://127.0.0.1:19090/")
                break
            except Exception:
                time.sleep(0.1)
        source = urllib.parse.quote("rerun+http://127.0.0.1:19876/proxy", safe="")
        chrome, call = devtools(f"http://127.0.0.1:19090/?url={source}&renderer=webgl")
        time.sleep(30)  # the viewer's wasm bundle, then the recording
        # The time ruler runs along the bottom panel: click at AT of its span.
        x0, x1, y = 205, 1570, 816
        x = x0 + (x1 - x0) * at / span
        call("Input.dispatchMouseEvent", type="mouseMoved", x=x, y=y)
        for kind in ["mousePressed", "mouseReleased"]:
            call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)
        call("Input.dispatchMouseEvent", type="mouseMoved", x=W // 2, y=H - 40)
        time.sleep(5)
        png = call("Page.captureScreenshot", format="png")["data"]
        with open(out, "wb") as f:
            f.write(base64.b64decode(png))
    finally:
        if chrome:
            chrome.kill()
        # `rerun` is a launcher that starts the viewer binary as a child:
        # end the whole group, or the server outlives the picture.
        os.killpg(server.pid, signal.SIGTERM)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], float(sys.argv[3]))
