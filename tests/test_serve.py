"""``rodopt serve``: the API in-process, the server as a process, the page in a real browser.

The browser tests drive Debian's Chromium through selenium and chromedriver
(both from the system, nothing downloaded); they skip, saying why, when no
browser is installed. Strokes are real input events (Chrome DevTools
``Input.dispatchMouseEvent`` / ``dispatchTouchEvent``), so the page sees the
same pointer events a mouse, a pen or a finger produce.
"""

import http.client
import json
import math
import os
import random
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")
from starlette.testclient import TestClient  # noqa: E402

import rodopt  # noqa: E402
from rodopt.serve.app import create_app  # noqa: E402
from rodopt.serve.solve import MAX_ARCS, MAX_BODY, MAX_POINTS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STATIC = ROOT / "src" / "rodopt" / "serve" / "static"
JSON = {"Content-Type": "application/json"}


def stroke(n=300, seed=0):
    """A hand-like stroke in pixels (y down): a sagging curve with a little wobble."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)
    x = 120 + 420 * t
    y = 140 + 160 * np.sin(2.6 * t) + 2.0 * np.sin(31 * t) + rng.normal(0, 0.2, n)
    return np.round(np.c_[x, y], 2)


def body(points=None, segments=60, **tables):
    points = stroke() if points is None else points
    data = {"sketch": {"points": np.asarray(points).tolist(), "flip_y": True, "scale": 0.001},
            "fit": {"segments": segments},
            "material": {"EI": 0.01, "rhoS": 0.05},
            "statics": {"stability": "check"}}
    data.update(tables)
    return data


def check_result(result):
    """A 200 answer is a result.json whose equilibrium holds: recomputed here from its numbers."""
    for key in ("lengths", "rest_curvatures", "equilibrium", "rest_shape", "fit", "stable",
                "critical_stiffness", "residual", "shape_error", "timings", "material"):
        assert key in result, key
    eq = result["equilibrium"]
    spline = rodopt.ArcSpline(eq["lengths"], eq["curvatures"], eq["theta0"], eq["origin"])
    n = len(result["lengths"])
    assert np.asarray(eq["nodes"]).shape == (n + 1, 2)
    np.testing.assert_allclose(spline.nodes(), eq["nodes"], rtol=0, atol=1e-9 * spline.length)
    m = result["material"]
    mat = rodopt.Material(EI=m["EI"], rhoS=m["rhoS"], g=m["g"])
    grad = rodopt.energy.gradient(spline, np.asarray(result["rest_curvatures"]), mat)
    # dE/dk_i is a moment times a length: compare with the rod's weight moment q L^2
    scale = mat.rhoS * mat.g * spline.length ** 2 * spline.length + mat.EI * 1e-12
    assert np.max(np.abs(grad)) <= 1e-7 * scale, (np.max(np.abs(grad)), scale)


def check_error(status, text):
    assert 400 <= status < 500, (status, text[:300])
    data = json.loads(text)
    assert set(data) == {"error"}
    assert isinstance(data["error"], str) and data["error"] and "\n" not in data["error"]
    return data["error"]


# ---------------------------------------------------------------------------
# the API in-process (Starlette's test client; one solver process)


@pytest.fixture(scope="module")
def client():
    app = create_app(workers=1, time_limit=30.0, allowed_hosts=["testserver"])
    with TestClient(app) as c:
        yield c


def test_page_is_served_whole_and_offline(client):
    page = client.get("/")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert '<svg id="canvas"' in page.text and 'src="app.js"' in page.text
    for path, kind in (("/app.js", "text/javascript"), ("/style.css", "text/css")):
        r = client.get(path)
        assert r.status_code == 200 and r.headers["content-type"].startswith(kind)
        assert r.content == (STATIC / path[1:]).read_bytes()
    # no CDN, no build step: nothing of the page names another host
    for name in ("index.html", "app.js", "style.css"):
        text = (STATIC / name).read_text()
        assert not re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}", text.replace(
            "http://www.w3.org/2000/svg", "")), name
    assert "default-src 'self'" in page.headers["content-security-policy"]
    info = client.get("/api/info").json()
    assert info["limits"] == {"body_bytes": MAX_BODY, "points": MAX_POINTS, "arcs": MAX_ARCS,
                              "time_limit": 30.0,
                              "animate": {"duration": 10.0, "fps": 60, "arcs": 200}}
    assert info["play"] is True and info["play_reason"] is None


def test_solve_answers_the_result_json_of_rodopt_solve(client, tmp_path):
    """The API's answer is result.json: the same scene through ``rodopt solve`` gives the same file."""
    data = body(name="sketch")
    r = client.post("/api/solve", json=data)
    assert r.status_code == 200, r.text
    answer = r.json()
    check_result(answer)
    assert answer["stable"] is True and answer["fit"]["segments"] == 60

    lines = ['name = "sketch"', "[sketch]", f"points = {json.dumps(data['sketch']['points'])}",
             "flip_y = true", "scale = 0.001", "[fit]", "segments = 60", "[material]",
             "EI = 0.01", "rhoS = 0.05", "[statics]", 'stability = "check"', "[output]",
             "plots = []"]
    (tmp_path / "sketch.toml").write_text("\n".join(lines) + "\n")
    out = subprocess.run([sys.executable, "-m", "rodopt", "solve", str(tmp_path / "sketch.toml"),
                          "--out", str(tmp_path / "out"), "-q"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    reference = json.loads((tmp_path / "out" / "sketch" / "result.json").read_text())

    def strip(value):
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items()
                    if "time" not in k and "timing" not in k and k != "source"}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value

    assert answer["source"] == "request"
    assert strip(answer) == strip(reference)


def test_output_plots_stability_adds_the_sweep(client):
    plain = client.post("/api/solve", json=body(segments=20)).json()
    swept = client.post("/api/solve", json=body(segments=20, output={"plots": ["stability"],
                                                                      "sweep": 5})).json()
    assert plain["stability_sweep"] is None
    assert len(swept["stability_sweep"]["EI"]) >= 5
    assert swept["equilibrium"] == plain["equilibrium"]


BAD = [
    ({"sketch": {"points": [[0, 0], [1, 1]]}, "fit": {"segments": 2}}, "[material]: missing"),
    (body(material={"EI": "stiff", "rhoS": 0.05}), "[material].EI: expected a number"),
    (body(segments=0), "[fit].segments"),
    (body(fit={"segmnts": 4}), "did you mean 'segments'"),
    ({"sketch": {"file": "/etc/passwd"}, "material": {"EI": 1, "rhoS": 1}}, "[sketch].file: file paths"),
    ({"sketch": {"svg": "cat.svg", "path": "tail"}, "material": {"EI": 1, "rhoS": 1}}, "[sketch].svg"),
    (body(points=[[0, 0], ["NaN", 1], [2, 2]]), "[sketch].points"),
    (body(statics={"rest_curvature_bounds": [3, -3]}), "[statics].rest_curvature_bounds"),
    (body(verify="yes"), "[verify]: expected a table"),
    ([1, 2, 3], "body: expected a JSON object"),
    ("sketch", "body: expected a JSON object"),
]


@pytest.mark.parametrize("data, message", BAD, ids=[m for _, m in BAD])
def test_bad_input_is_400_naming_the_field(client, data, message):
    r = client.post("/api/solve", json=data)
    assert r.status_code == 400
    assert message in check_error(r.status_code, r.text)


@pytest.mark.parametrize("raw, message", [
    (b'{"sketch": {"points": [[0, 0], [NaN, 1]]}}', "got NaN"),
    (b'{"sketch": Infinity}', "got Infinity"),
    (b'{"sketch": {"points": [[0, 0], [1e400, 1]]}, "material": {"EI": 1, "rhoS": 1}}',
     "[sketch].points: expected finite coordinates"),
    (b'{"sketch": ', "invalid JSON"),
    (b"\xff\xfe{}", "expected UTF-8"),
    (b"[" * 100000 + b"]" * 100000, "nested too deeply"),
])
def test_malformed_json_is_400(client, raw, message):
    r = client.post("/api/solve", content=raw, headers=JSON)
    assert r.status_code == 400 and message in check_error(r.status_code, r.text)


def test_limits_are_413(client):
    big = b'{"sketch": {"points": [' + b"[0.0, 0.0], " * (MAX_BODY // 12) + b"[1, 1]]}}"
    r = client.post("/api/solve", content=big, headers=JSON)
    assert r.status_code == 413 and "1 MiB" in check_error(r.status_code, r.text)
    pts = np.c_[np.arange(MAX_POINTS + 1) * 0.01, np.zeros(MAX_POINTS + 1)].tolist()
    r = client.post("/api/solve", json=body(points=pts))
    assert r.status_code == 413 and "[sketch].points" in check_error(r.status_code, r.text)
    r = client.post("/api/solve", json=body(segments=MAX_ARCS + 1))
    assert r.status_code == 413 and "[fit].segments" in check_error(r.status_code, r.text)
    gates = pts[:MAX_ARCS + 2]
    r = client.post("/api/solve", json=body(points=gates, segments=None,
                                             fit={}) | {"sketch": {"points": gates,
                                                                   "tangents": [[1, 0]] * len(gates)}})
    assert r.status_code == 413 and "[sketch].tangents" in check_error(r.status_code, r.text)
    r = client.post("/api/solve", json=body(fit={"tolerance": 1e-13}))
    assert r.status_code == 413 and "[fit].tolerance" in check_error(r.status_code, r.text)
    # exactly at the limits is fine
    r = client.post("/api/solve", json=body(points=stroke(MAX_POINTS), segments=200))
    assert r.status_code == 200, r.text


def test_content_type_method_route_and_query_errors(client):
    r = client.post("/api/solve", content=json.dumps(body()), headers={"Content-Type": "text/plain"})
    assert r.status_code == 415 and "Content-Type" in check_error(r.status_code, r.text)
    r = client.post("/api/solve", content=json.dumps(body()))
    assert r.status_code == 415
    r = client.get("/api/solve")
    assert r.status_code == 405 and "GET /api/solve" in check_error(r.status_code, r.text)
    r = client.get("/etc/passwd")
    assert r.status_code == 404 and check_error(r.status_code, r.text)
    r = client.post("/api/solve?client=a%20b&seq=1", json=body())
    assert r.status_code == 400 and "client" in check_error(r.status_code, r.text)
    r = client.post("/api/solve?client=page&seq=-1", json=body())
    assert r.status_code == 400 and "seq" in check_error(r.status_code, r.text)


def test_a_request_not_newer_than_the_last_is_409(client):
    assert client.post("/api/solve?client=p409&seq=5", json=body(segments=10)).status_code == 200
    r = client.post("/api/solve?client=p409&seq=5", json=body(segments=10))
    assert r.status_code == 409 and "superseded" in check_error(r.status_code, r.text)
    assert client.post("/api/solve?client=p409&seq=6", json=body(segments=10)).status_code == 200
    assert client.post("/api/solve?client=other&seq=1", json=body(segments=10)).status_code == 200


def test_solver_failure_is_422():
    """The status of each error class: a solver that did not converge is 422, the rest 400."""
    from rodopt.serve.solve import status_of

    assert status_of(rodopt.SolverError("x")) == 422
    assert status_of(rodopt.InfeasibleError("x")) == 400


# ---------------------------------------------------------------------------
# POST /api/simulate: the play button's motion


def solved(client, data):
    """The /api/solve answer of a /api/simulate body: equilibrium nodes and arc lengths."""
    r = client.post("/api/solve", json={k: v for k, v in data.items() if k != "animate"})
    assert r.status_code == 200, r.text
    return np.asarray(r.json()["equilibrium"]["nodes"]), np.asarray(r.json()["lengths"])


def test_simulate_pulls_and_releases_from_the_equilibrium(client):
    """The defaults: 3 s at 30 fps, half the rod's weight on the tip for 0.5 s, damping 0.3."""
    data = body(segments=30, animate={})
    r = client.post("/api/simulate", json=data)
    assert r.status_code == 200, r.text
    motion = r.json()
    eq, lengths = solved(client, data)
    t, nodes = np.asarray(motion["t"]), np.asarray(motion["nodes"])
    assert abs(len(t) - (3 * 30 + 1)) <= 1 and nodes.shape == (len(t), 31, 2)
    assert len(motion["energy"]) == len(t) == motion["stats"]["frames"]
    np.testing.assert_allclose(np.diff(t), 1 / 30, rtol=1e-9)
    np.testing.assert_allclose(nodes[0], eq, rtol=0, atol=1e-12)
    L = np.sum(lengths)
    m = motion["animate"]
    q = 0.05 * 9.81
    assert m["duration"] == 3 and m["fps"] == 30 and m["until"] == 0.5 and m["damping"] == 0.3
    np.testing.assert_allclose(m["pull"], [0.0, -0.5 * q * L], rtol=1e-12)
    # pulled down: the tip is lower at the release than at rest; the rod moves a lot
    released = int(np.argmin(np.abs(t - 0.5)))
    assert nodes[released, -1, 1] < eq[-1, 1] - 0.1 * L
    deviation = np.max(np.hypot(*(nodes - eq[None]).transpose(2, 0, 1)), axis=1)
    assert deviation.max() > 0.3 * L
    # the clamp holds, every arc keeps its length (chords of arcs, at most the arc length)
    np.testing.assert_allclose(nodes[:, 0], np.broadcast_to(eq[0], (len(t), 2)), atol=1e-12)
    assert np.all(np.hypot(*np.diff(nodes, axis=1).transpose(2, 0, 1)) <= lengths * (1 + 1e-12))
    # damped: back near the equilibrium at the end, with less energy than at the release
    assert deviation[-1] < 0.01 * L, deviation[-1] / L
    assert motion["energy"][-1] < motion["energy"][released]
    assert motion["stats"]["integrator"] == "midpoint" and motion["stats"]["success"] is True


def test_simulate_frames_are_rodopt_simulate_at_fps(client):
    """Given settings, the frames are those of rodopt.simulate of the solved scene, k/fps apart."""
    from rodopt.dynamics.simulate import default_step
    from rodopt.io.pipeline import solve_scene
    from rodopt.serve.solve import scene_from_body

    animate = {"duration": 2.0, "fps": 20, "pull": [0.05, -0.1], "until": 0.3,
               "damping": 0.5}
    r = client.post("/api/simulate", json=body(segments=20, animate=animate))
    assert r.status_code == 200, r.text
    motion = r.json()
    assert len(motion["t"]) == 2 * 20 + 1 and motion["animate"] == animate
    inverse = solve_scene(scene_from_body(body(segments=20))).inverse
    frame = 1 / 20
    dt = frame / max(1, round(frame / default_step(inverse.equilibrium.lengths, inverse.material)))
    assert motion["stats"]["dt"] == pytest.approx(dt, rel=1e-12)
    traj = rodopt.simulate(inverse, duration=2.0, dt=dt, tip_force=(0.05, -0.1), force_until=0.3,
                           damping=0.5, integrator="midpoint")
    every = round(frame / dt)
    np.testing.assert_allclose(motion["t"], traj.t[::every], rtol=0, atol=1e-12)
    np.testing.assert_allclose(motion["nodes"], traj.nodes()[::every], rtol=0, atol=1e-12)
    np.testing.assert_allclose(motion["angles"], traj.angles[::every], rtol=0, atol=1e-12)
    np.testing.assert_allclose(motion["energy"], traj.energy()[::every], rtol=1e-12, atol=1e-15)


BAD_ANIMATE = [
    ({"duration": 0}, 400, "[animate].duration: expected a positive number"),
    ({"duration": "long"}, 400, "[animate].duration: expected a real number, got 'long'"),
    ({"duration": 10.5}, 413, "[animate].duration: at most 10 s"),
    ({"fps": 61}, 413, "[animate].fps: at most 60"),
    ({"fps": 24.5}, 400, "[animate].fps: expected an integer"),
    ({"pull": [0, "down"]}, 400, "[animate].pull: expected [fx, fy]"),
    ({"pull": [0, -1, 0]}, 400, "[animate].pull"),
    ({"until": -1}, 400, "[animate].until: expected a non-negative number"),
    ({"damping": True}, 400, "[animate].damping: expected a real number, got True"),
    ({"dampin": 0.1}, 400, "did you mean 'damping'"),
    ("fast", 400, "[animate]: expected a table"),
]


@pytest.mark.parametrize("animate, status, message", BAD_ANIMATE, ids=[m for _, _, m in BAD_ANIMATE])
def test_simulate_bad_animate_fields(client, animate, status, message):
    r = client.post("/api/simulate", json=body(segments=10, animate=animate))
    assert r.status_code == status and message in check_error(r.status_code, r.text)


def test_simulate_shares_the_errors_and_rules_of_solve(client):
    r = client.post("/api/simulate", json=body(material={"EI": -1, "rhoS": 0.05}, animate={}))
    assert r.status_code == 400 and "[material].EI" in check_error(r.status_code, r.text)
    r = client.post("/api/simulate", json=body(segments=201, animate={}))
    assert r.status_code == 413 and "at most 200 arcs" in check_error(r.status_code, r.text)
    gates = {"points": [[i, 0] for i in range(252)], "tangents": [[1, 0]] * 252, "scale": 0.001}
    r = client.post("/api/simulate", json=body(fit={}, animate={}) | {"sketch": gates})
    assert r.status_code == 413 and "the fit has 251 arcs; at most 200 can be animated" in \
        check_error(r.status_code, r.text)
    r = client.post("/api/simulate", json=body(material={"EI": 0.01, "rhoS": 0.05, "g": 0},
                                               animate={"duration": 0.1}))
    assert r.status_code == 200 and r.json()["animate"]["pull"][1] < 0     # a pull without weight
    r = client.post("/api/simulate", content=b'{"animate": }', headers=JSON)
    assert r.status_code == 400 and "invalid JSON" in check_error(r.status_code, r.text)
    r = client.post("/api/solve", json=body(animate={}))
    assert r.status_code == 400 and "[animate]: not accepted by /api/solve" in \
        check_error(r.status_code, r.text)
    short = body(segments=10, animate={"duration": 0.1})
    assert client.post("/api/simulate?client=s409&seq=3", json=short).status_code == 200
    r = client.post("/api/simulate?client=s409&seq=3", json=short)
    assert r.status_code == 409 and "superseded" in check_error(r.status_code, r.text)


def slow_body():
    """A legitimately slow request (several seconds): 1,000 stability analyses of 2,000 arcs."""
    return body(points=stroke(4000), segments=MAX_ARCS,
                output={"plots": ["stability"], "sweep": 1000})


def test_time_limit_is_503_and_the_server_recovers():
    app = create_app(workers=1, time_limit=0.5, allowed_hosts=["testserver"])
    with TestClient(app) as c:
        r = c.post("/api/solve", json=slow_body())
        assert r.status_code == 503 and "time limit of 0.5 s" in json.loads(r.text)["error"]
        r = c.post("/api/solve", json=body(segments=10))     # a fresh solver process answers
        assert r.status_code == 200, r.text
        assert app.state.pool.restarts == 1
        r = c.post("/api/simulate", json=body(segments=200, animate={"duration": 10, "fps": 60}))
        assert r.status_code == 503 and "time limit of 0.5 s" in json.loads(r.text)["error"]
        assert c.post("/api/solve", json=body(segments=10)).status_code == 200
        assert app.state.pool.restarts == 2


# ---------------------------------------------------------------------------
# the server as a process: `rodopt serve`


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``rodopt serve`` in a subprocess, on a free port."""

    def __init__(self, *args):
        self.port = free_port()
        cmd = [sys.executable, "-m", "rodopt", "serve", "--port", str(self.port), *args]
        self.proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
        self.first_line = self.proc.stderr.readline()
        self.url = f"http://127.0.0.1:{self.port}/"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:          # the solvers are warm once /api/solve answers
            try:
                status, _ = self.post(body(segments=4))
                if status == 200:
                    break
            except OSError:
                time.sleep(0.1)
        else:
            raise RuntimeError(f"rodopt serve did not answer: {self.first_line}")

    def post(self, data, path="/api/solve", headers=JSON, raw=None, timeout=60):
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        try:
            conn.request("POST", path, body=raw if raw is not None else json.dumps(data),
                         headers=headers)
            r = conn.getresponse()
            return r.status, r.read().decode("utf-8", "replace")
        finally:
            conn.close()

    def alive(self):
        return self.proc.poll() is None and self.post(body(segments=4))[0] == 200

    def stop(self):
        self.proc.terminate()
        try:
            code = self.proc.wait(15)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
        rest = self.proc.stderr.read()
        self.proc.stderr.close()
        return code, rest


@pytest.fixture(scope="module")
def server():
    # (a time limit under the clients' 60 s timeout but far above any fuzz body's solve: the
    # tests check answers, not speed; the 503 of the default 10 s limit has its own test. On
    # a slow machine, 2026-12-21, five fuzz bodies took 9 to 17 s and came back 503)
    s = Server("--time-limit", "50")
    yield s
    code, rest = s.stop()
    assert "Traceback" not in rest, rest


def children(pid):
    """Process ids whose parent is ``pid`` (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _stat_fields(pid):
    """Fields of /proc/PID/stat after the command name, or None when the process is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def start_time(pid):
    fields = _stat_fields(pid)
    return None if fields is None else fields[19]


def alive(pid, started):
    """The process ``pid`` that started at ``started`` runs (not gone, not a zombie, not
    its pid reused by another process)."""
    fields = _stat_fields(pid)
    return fields is not None and fields[0] != "Z" and fields[19] == started


def test_serve_prints_its_url_and_stops_cleanly():
    s = Server("--workers", "2")
    assert s.first_line.strip() == f"rodopt serve: http://127.0.0.1:{s.port}/ (Ctrl-C stops)"
    workers = ([(pid, start_time(pid)) for pid in children(s.proc.pid)]
               if Path("/proc/self/stat").exists() else [])
    code, rest = s.stop()
    # stopped like Ctrl-C: the command's "interrupted" line and status, no traceback
    assert code == 130 and rest == "rodopt: interrupted\n"
    # the solver processes went with it (within seconds on a loaded machine: a worker that
    # was running when the server stopped finishes its exit after the parent's)
    for pid, started in workers:
        deadline = time.monotonic() + 10.0
        while alive(pid, started) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not alive(pid, started), f"solver process {pid} outlived the server"


def test_serve_on_another_host_warns():
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "rodopt", "serve", "--host", "0.0.0.0",
                             "--port", str(port), "--workers", "1"], stderr=subprocess.PIPE,
                            text=True)
    try:
        line = proc.stderr.readline()
        assert line.startswith("rodopt serve: warning: listening on 0.0.0.0") and "--host 127.0.0.1" in line
        assert proc.stderr.readline().startswith(f"rodopt serve: http://0.0.0.0:{port}/")
    finally:
        proc.terminate()
        proc.wait(15)
        proc.stderr.close()


def test_serve_port_in_use_is_one_line(server):
    r = subprocess.run([sys.executable, "-m", "rodopt", "serve", "--port", str(server.port)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.startswith(f"rodopt: error: --port: cannot listen on 127.0.0.1:{server.port}")
    assert r.stderr.count("\n") == 1


def test_latest_request_wins_for_one_page(server):
    """A newer request of the same page stops the older one's solve; other pages are not affected."""
    answers = {}

    def send(name, data, query):
        answers[name] = server.post(data, path=f"/api/solve?{query}")

    slow = threading.Thread(target=send, args=("slow", slow_body(), "client=pageA&seq=1"))
    slow.start()
    time.sleep(0.5)
    send("other", body(segments=12), "client=pageB&seq=1")
    send("new", body(segments=12), "client=pageA&seq=2")
    slow.join(60)
    assert answers["new"][0] == 200 and answers["other"][0] == 200
    assert answers["slow"][0] == 409
    assert "superseded" in check_error(*answers["slow"])
    check_result(json.loads(answers["new"][1]))
    assert server.alive()


def test_fuzz_1000_bodies(server):
    """Random and malformed bodies: each is a 200 whose result verifies or a 4xx with one line."""
    rng = random.Random(14)
    counts = {}
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=60)
    for i in range(1000):
        raw, headers = fuzz_case(rng, i)
        try:
            conn.request("POST", "/api/solve", body=raw, headers=headers)
            r = conn.getresponse()
            status, text = r.status, r.read().decode("utf-8", "replace")
            if r.getheader("connection", "").lower() == "close":
                conn.close()
        except (http.client.HTTPException, OSError):
            conn.close()         # the server may close a connection after a 413 mid-body
            conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=60)
            status, text = server.post(None, raw=raw, headers=headers)
        counts[status] = counts.get(status, 0) + 1
        if status == 200:
            check_result(json.loads(text))
        else:
            check_error(status, text)
    conn.close()
    assert server.alive()
    assert counts.get(200, 0) >= 150 and counts.get(400, 0) >= 300, counts
    assert counts.get(413, 0) >= 10 and counts.get(415, 0) >= 10, counts


def _junk(rng, depth=0):
    makers = [lambda: None, lambda: True, lambda: rng.uniform(-1e6, 1e6),
              lambda: rng.randrange(-5, 5000), lambda: "NaN",
              lambda: "".join(rng.choice("ab{}[]\"\\\u00e9 ") for _ in range(rng.randrange(8))),
              lambda: [[rng.uniform(-9, 9), rng.uniform(-9, 9)] for _ in range(rng.randrange(6))],
              lambda: [_junk(rng, depth + 1) for _ in range(rng.randrange(4))],
              lambda: {rng.choice(["points", "EI", "x", "segments"]): _junk(rng, depth + 1)}]
    return makers[rng.randrange(len(makers) if depth < 3 else len(makers) - 2)]()


def _random_scene(rng):
    n = rng.randrange(2, 400)
    steps = np.random.default_rng(rng.randrange(1 << 30)).normal(0, 1, (n, 2)) + [3.0, 0.5]
    pts = np.round(np.cumsum(steps, axis=0) * rng.choice([1, 5, 20]), rng.choice([0, 2, 6]))
    data = {"sketch": {"points": pts.tolist(), "flip_y": rng.random() < 0.7,
                       "scale": rng.choice([0.001, 0.01, 1.0])},
            "fit": ({"segments": rng.randrange(1, 120)} if rng.random() < 0.85
                    else {"tolerance": rng.choice([1e-3, 1e-2, 0.5])}),
            "material": ({"EI": 10 ** rng.uniform(-6, 1), "rhoS": 10 ** rng.uniform(-3, 0)}
                         if rng.random() < 0.7 else
                         {"young": 10 ** rng.uniform(6, 10), "radius": 10 ** rng.uniform(-4, -2),
                          "density": rng.uniform(100, 3000)}),
            "statics": {"stability": rng.choice(["check", "check", "none"])}}
    if rng.random() < 0.03:       # an NLP: one shape only, so that each solver process builds it once
        data["statics"]["stability"] = "enforce"
        data["fit"] = {"segments": 8}
    if rng.random() < 0.1:
        data["statics"]["stability_margin"] = rng.choice([0.0, 0.01, 0.5])
    return data


def _mutate(rng, data):
    table = rng.choice(list(data))
    if isinstance(data[table], dict) and data[table] and rng.random() < 0.7:
        key = rng.choice(list(data[table]))
        data[table][key] = _junk(rng)
    elif rng.random() < 0.5:
        data[table] = _junk(rng)
    else:
        data[rng.choice(["output", "verify", "sketchh", "name", "fit"])] = _junk(rng)
    return data


def fuzz_case(rng, i):
    """Body bytes and headers of fuzz case ``i``."""
    kind = i % 10
    if kind in (0, 1, 2, 3):                       # valid scenes of all sorts
        return json.dumps(_random_scene(rng)).encode(), JSON
    if kind in (4, 5):                             # one field of a valid scene broken
        return json.dumps(_mutate(rng, _random_scene(rng))).encode(), JSON
    if kind == 6:                                  # random JSON
        return json.dumps(_junk(rng)).encode(), JSON
    if kind == 7:                                  # NaN and infinities, as JSON would not have them
        text = json.dumps(_random_scene(rng))
        for word in ("NaN", "Infinity", "-Infinity", '"NaN"', "1e999"):
            if rng.random() < 0.5:
                text = re.sub(r"\d+\.\d+", word, text, count=rng.randrange(1, 4))
        return text.encode(), JSON
    if kind == 8:                                  # huge arrays, huge bodies
        if rng.random() < 0.5:
            n = MAX_POINTS + rng.randrange(1, 2000)
            return json.dumps({"sketch": {"points": [[j, 0] for j in range(n)]},
                               "material": {"EI": 1, "rhoS": 1}, "fit": {"segments": 3}}).encode(), JSON
        if rng.random() < 0.5:
            return b'{"sketch": {"points": [' + b"[1,2]," * (MAX_BODY // 6 + 10) + b"[1,2]]}}", JSON
        return json.dumps(body(segments=rng.randrange(MAX_ARCS + 1, 10 ** 6))).encode(), JSON
    # not JSON, or not said to be
    choice = rng.randrange(4)
    if choice == 0:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))), JSON
    if choice == 1:
        return json.dumps(body(segments=5)).encode(), {"Content-Type": rng.choice(
            ["text/plain", "application/x-www-form-urlencoded", "multipart/form-data", "json"])}
    if choice == 2:
        return b"sketch=1&material=2", {}
    return "{\"sketch\": {\"points\": [[0, 0], [1, 1]]}, \"x\": \"\u00e9\ud800\"}".encode(
        "utf-8", "surrogatepass"), JSON


# ---------------------------------------------------------------------------
# the page in a real browser (Debian's Chromium, selenium, the system chromedriver)


def _browser_or_skip():
    try:
        from selenium import webdriver  # noqa: F401
    except ImportError:
        pytest.skip("selenium is not installed (pip install -e '.[test]')")
    chromium = next((p for p in (shutil.which("chromium"), "/usr/bin/chromium") if p and
                     os.path.exists(p)), None)
    driver = next((p for p in (shutil.which("chromedriver"), "/usr/bin/chromedriver") if p and
                   os.path.exists(p)), None)
    if chromium is None or driver is None:
        pytest.skip("no Chromium and chromedriver on this machine "
                    "(apt-get install chromium chromium-driver; .ci/run does)")
    return chromium, driver


@pytest.fixture(scope="module")
def browser(server, tmp_path_factory):
    chromium, driver = _browser_or_skip()
    os.environ.setdefault("SE_OFFLINE", "true")      # selenium manager: download nothing
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
                "--no-first-run", "--disable-background-networking", "--disable-component-update",
                "--disable-sync", "--window-size=1280,800", "--disable-dev-shm-usage"):
        options.add_argument(arg)
    options.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    downloads = tmp_path_factory.mktemp("downloads")
    options.add_experimental_option("prefs", {
        "download.default_directory": str(downloads), "download.prompt_for_download": False,
        # "Export scene" saves two files; Chrome asks a person once to allow that
        "profile.default_content_setting_values.automatic_downloads": 1})
    d = webdriver.Chrome(options=options, service=Service(driver))
    d.downloads = downloads
    try:
        yield d
    finally:
        d.quit()


@pytest.fixture
def page(browser, server):
    browser.get(server.url)
    browser.execute_script("return document.readyState")
    return browser


def _box(d):
    return d.execute_script("const b = document.getElementById('canvas').getBoundingClientRect();"
                            "return [b.left, b.top];")


def draw(d, points, pointer="mouse"):
    """A stroke of real input events through the browser (points in canvas pixels)."""
    left, top = _box(d)
    pts = [(left + x, top + y) for x, y in points]
    if pointer == "touch":
        send = lambda kind, p: d.execute_cdp_cmd("Input.dispatchTouchEvent", {  # noqa: E731
            "type": kind, "touchPoints": [] if kind == "touchEnd" else [{"x": p[0], "y": p[1]}]})
        send("touchStart", pts[0])
        for p in pts[1:]:
            send("touchMove", p)
        send("touchEnd", pts[-1])
        return
    def send(kind, p):
        d.execute_cdp_cmd("Input.dispatchMouseEvent", {
            "type": kind, "x": p[0], "y": p[1], "button": "left", "clickCount": 1,
            "buttons": 0 if kind == "mouseReleased" else 1, "pointerType": pointer,
            "force": 0.5})
    send("mousePressed", pts[0])
    for p in pts[1:]:
        send("mouseMoved", p)
    send("mouseReleased", pts[-1])


def state(d):
    return d.execute_script("const s = window.rodoptPage.state; return {result: s.result, "
                            "body: s.body, points: s.points, latency: s.latency, error: s.error, "
                            "shownSeq: s.shownSeq, penUpSeq: s.penUpSeq, solves: s.solves, "
                            "status: document.getElementById('status').textContent};")


def wait(d, condition, what, timeout=60):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        s = state(d)
        if s["error"]:
            raise AssertionError(f"page error while waiting for {what}: {s['error']}")
        if condition(s):
            return s
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}: {state(d)['status']}")


def after_pen_up(s):
    return s["latency"] is not None and s["shownSeq"] >= (s["penUpSeq"] or 1 << 40)


def polyline(d, element):
    text = d.execute_script(f"return document.getElementById('{element}').getAttribute('points')")
    return np.array([[float(v) for v in p.split(",")] for p in text.split()])


def set_input(d, element, value):
    d.execute_script("const el = document.getElementById(arguments[0]);"
                     "if (el.type === 'checkbox') el.checked = arguments[1]; else el.value = arguments[1];"
                     "el.dispatchEvent(new Event('change'));", element, value)


def test_browser_stroke_is_stable_and_drawn_as_the_api_answers(page, server):
    points = stroke(300)
    draw(page, points)
    s = wait(page, after_pen_up, "the result of the pen-up")
    assert s["status"].startswith("stable | EI 0.0100 vs EI_c")
    assert len(s["body"]["sketch"]["points"]) == 300 and s["result"]["fit"]["segments"] == 60
    np.testing.assert_allclose(s["body"]["sketch"]["points"], points, atol=0.011)
    # the API, asked independently with the page's request, gives the result the page holds
    status, text = server.post(s["body"])
    assert status == 200
    api = json.loads(text)
    check_result(api)
    assert api["equilibrium"] == s["result"]["equilibrium"]
    # and the page draws that equilibrium: node i is point 8 i of its polyline, in pixels
    nodes_px = np.asarray(api["equilibrium"]["nodes"]) / 0.001 * [1, -1]
    drawn = polyline(page, "equilibrium")
    per_arc = page.execute_script("return window.rodoptPage.SAMPLES_PER_ARC")
    assert drawn.shape == (60 * per_arc + 1, 2)
    np.testing.assert_allclose(drawn[::per_arc], nodes_px, atol=0.006)
    # the equilibrium is the drawn stroke (no bound is active): within the fit error
    assert np.max(np.abs(drawn[::per_arc] - nodes_px)) < 0.01
    rest = polyline(page, "rest")
    rest_px = np.asarray(api["rest_shape"]["nodes"]) / 0.001 * [1, -1]
    np.testing.assert_allclose(rest[::per_arc], rest_px, atol=0.006)
    assert page.execute_script("return document.querySelectorAll('#clamp line').length") == 6
    trip = page.execute_script("return window.rodoptPage.state.roundTrip")
    print(f"\npen-up to drawn result: {s['latency']:.1f} ms (300 points, 60 arcs; round trip "
          f"{trip:.1f} ms, solve {1e3 * s['result']['timings']['total']:.1f} ms); "
          f"{s['solves']} solves while drawing and at pen-up")
    assert f"pen-up to result {s['latency']:.1f} ms" in s["status"]


@pytest.mark.parametrize("pointer", ["pen", "touch"])
def test_browser_pen_and_touch_draw_too(page, pointer):
    draw(page, stroke(80, seed=3), pointer)
    s = wait(page, after_pen_up, f"a {pointer} stroke")
    assert len(s["points"]) == 80 and s["result"]["stable"] is True


def test_browser_bound_change_re_solves(page):
    draw(page, stroke(200))
    free = wait(page, after_pen_up, "the unbounded result")
    k0 = np.asarray(free["result"]["rest_curvatures"])
    cap = float(np.round(0.6 * np.max(np.abs(k0)), 3))
    seq = free["shownSeq"]
    set_input(page, "k0-min", -cap)
    set_input(page, "k0-max", cap)
    set_input(page, "bounded", True)
    s = wait(page, lambda s: s["shownSeq"] > seq and s["result"] and
             s["result"]["statics"]["rest_curvature_bounds"] == [-cap, cap], "the bounded result")
    bounded = np.asarray(s["result"]["rest_curvatures"])
    assert np.max(np.abs(bounded)) <= cap * (1 + 1e-6)
    assert s["result"]["shape_error"] > 0 and s["result"]["stable"] is True
    assert s["result"]["solver"]["method"] != "closed-form"
    assert "method " + s["result"]["solver"]["method"] in s["status"]
    set_input(page, "bounded", False)


def test_browser_export_is_a_scene_rodopt_solve_reproduces(page, tmp_path):
    draw(page, stroke(150, seed=5))
    set_input(page, "segments", 40)
    s = wait(page, lambda s: s["result"] and s["result"]["fit"]["segments"] == 40
             and s["latency"] is not None, "the 40-arc result")
    files = page.execute_script("return window.rodoptPage.exportFiles()")
    assert set(files) == {"scene.toml", "sketch.csv", "result.json"}
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    assert json.loads(files["result.json"]) == s["result"]
    r = subprocess.run([sys.executable, "-m", "rodopt", "solve", str(tmp_path / "scene.toml"),
                        "--out", str(tmp_path / "out"), "--no-plots", "-q"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    again = json.loads((tmp_path / "out" / "sketch" / "result.json").read_text())
    for key in ("lengths", "rest_curvatures", "curvatures", "stable", "critical_stiffness"):
        np.testing.assert_allclose(again[key], s["result"][key], rtol=1e-12, atol=0)
    np.testing.assert_allclose(again["equilibrium"]["nodes"], s["result"]["equilibrium"]["nodes"],
                               rtol=0, atol=1e-12)
    # the buttons download the same files
    for name in ("scene.toml", "sketch.csv", "result.json"):
        (page.downloads / name).unlink(missing_ok=True)
    page.find_element("id", "export-scene").click()
    page.find_element("id", "export-result").click()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and not all(
            (page.downloads / n).is_file() for n in ("scene.toml", "sketch.csv", "result.json")):
        time.sleep(0.1)
    for name in ("scene.toml", "sketch.csv"):
        assert (page.downloads / name).read_text() == files[name]
    set_input(page, "segments", 60)


def test_browser_undo_clear_and_play(page):
    play = page.find_element("id", "play")
    assert play.is_enabled() and play.text == "Play" and "release" in play.get_attribute("title")
    draw(page, stroke(100, seed=7))
    first = wait(page, after_pen_up, "the first stroke")
    page.find_element("id", "clear").click()
    s = state(page)
    assert s["points"] == [] and s["result"] is None and s["status"] == "Draw a stroke to start."
    assert polyline(page, "equilibrium").size == 0 if page.execute_script(
        "return document.getElementById('equilibrium').getAttribute('points')") else True
    page.find_element("id", "undo").click()
    s = wait(page, lambda s: s["result"] is not None, "the stroke brought back")
    assert s["points"] == first["points"]
    assert s["result"]["equilibrium"] == first["result"]["equilibrium"]


def _play_view(d):
    return d.execute_script(
        "const s = window.rodoptPage.state, p = s.play;"
        "return {phase: p ? p.phase : null, frame: p ? p.frame : null, last: s.lastPlay,"
        "points: document.getElementById('motion').getAttribute('points') || '',"
        "ghost: document.getElementById('equilibrium').classList.contains('playing'),"
        "button: document.getElementById('play').textContent, status: s.playNote};")


def _points(text):
    return np.array([[float(v) for v in p.split(",")] for p in text.split()])


def test_browser_play_moves_the_rod_and_brings_it_back(page, server):
    """Play: the drawn rod moves (the frames the API answers), then comes back to rest; Stop stops."""
    draw(page, stroke(150, seed=2))
    s = wait(page, after_pen_up, "the stroke to play")
    set_input(page, "duration", 2)           # the play settings do not solve again
    set_input(page, "damping", 0.6)
    eq = polyline(page, "equilibrium")
    per_arc = page.execute_script("return window.rodoptPage.SAMPLES_PER_ARC")
    request = page.execute_script("return window.rodoptPage.playBody()")
    status, text = server.post(request, path="/api/simulate")
    assert status == 200, text
    frames_px = np.asarray(json.loads(text)["nodes"]) / 0.001 * [1, -1]
    page.find_element("id", "play").click()
    samples, view = [], _play_view(page)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        view = _play_view(page)
        if view["phase"] == "playing" and view["points"]:
            assert view["ghost"] and view["button"] == "Stop"
            samples.append((view["frame"], _points(view["points"])))
        elif view["phase"] is None:
            break
        time.sleep(0.03)
    assert view["phase"] is None and view["last"] == {"frames": 61, "shown": view["last"]["shown"],
                                                      "lastFrame": 60, "stopped": False}
    assert view["points"] == "" and not view["ghost"] and view["button"] == "Play"
    assert view["status"].startswith("2 s, pull ") and "damping 0.6" in view["status"]
    assert state(page)["shownSeq"] == s["shownSeq"]
    assert len({k for k, _ in samples}) >= 10, [k for k, _ in samples]
    for k, drawn in samples:       # each drawn frame is the API's frame k, node i at point 8 i
        assert drawn.shape == eq.shape
        np.testing.assert_allclose(drawn[::per_arc], frames_px[k], atol=0.006)
    moved = [np.max(np.hypot(*(drawn - eq).T)) for _, drawn in samples]
    assert max(moved) > 100, moved          # the rod is 500 px long, pulled by half its weight
    assert samples[-1][0] >= 50 and moved[-1] < 5, (samples[-1][0], moved[-1])
    # a second press stops a play
    page.find_element("id", "play").click()
    wait_for = time.monotonic() + 60
    while time.monotonic() < wait_for and _play_view(page)["phase"] != "playing":
        time.sleep(0.03)
    page.find_element("id", "play").click()
    view = _play_view(page)
    assert view["phase"] is None and view["last"]["stopped"] is True and view["points"] == ""
    assert view["last"]["lastFrame"] < 60
    set_input(page, "duration", 3)
    set_input(page, "damping", 0.3)


def test_browser_screenshot_tail_over_a_character(page, tmp_path):
    """The paper's teaser in the page: a cat drawn as a dropped picture, its tail drawn over it.

    Saved to docs/img/serve.png when RODOPT_UPDATE_SCREENSHOT=1.
    """
    svg = (ROOT / "models" / "data" / "cat.svg").read_text()
    svg = svg.replace('width="600mm" height="420mm"', 'width="600" height="420"')
    svg = re.sub(r'<path id="tail".*?/>', "", svg, flags=re.S)
    picture = tmp_path / "cat.svg"
    picture.write_text(svg)
    page.find_element("id", "background").send_keys(str(picture))
    page.execute_script("document.getElementById('picture').getAttribute('href')")
    tail = rodopt.load_svg(ROOT / "models" / "data" / "cat.svg", "tail", samples=120, flip_y=False)
    set_input(page, "EI", 0.0065)
    set_input(page, "rhoS", 0.08)
    set_input(page, "segments", 16)
    draw(page, np.round(tail, 2))
    s = wait(page, after_pen_up, "the tail")
    assert s["status"].startswith("stable") and s["result"]["fit"]["segments"] == 16
    assert page.execute_script("return document.getElementById('picture')"
                               ".getAttribute('visibility')") == "visible"
    shot = tmp_path / "serve.png"
    page.save_screenshot(str(shot))
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if os.environ.get("RODOPT_UPDATE_SCREENSHOT") == "1":
        shutil.copy(shot, ROOT / "docs" / "img" / "serve.png")
    for name, value in (("EI", 0.01), ("rhoS", 0.05), ("segments", 60)):
        set_input(page, name, value)


# ---------------------------------------------------------------------------
# the commands and code of docs/serve.md


def test_docs_python_example_runs_against_the_server(server, capsys):
    text = (ROOT / "docs" / "serve.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 1 and "127.0.0.1:8000" in blocks[0]
    exec(compile(blocks[0].replace("127.0.0.1:8000", f"127.0.0.1:{server.port}"),
                 "docs/serve.md", "exec"), {"__name__": "docs"})
    stable, ei_c, nodes, frames, first_is_equilibrium = capsys.readouterr().out.split()
    assert stable == "True" and float(ei_c) > 0 and nodes == "9"
    assert frames == "51" and first_is_equilibrium == "True"


def test_docs_commands_run(tmp_path):
    """``rodopt serve`` and its options line, as docs/serve.md writes them (free ports)."""
    text = (ROOT / "docs" / "serve.md").read_text()
    commands = [line for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S)
                for line in block.splitlines()]
    assert commands == ['pip install -e ".[serve]"', "rodopt serve",
                        "rodopt serve --port 8001 --open --workers 2 --time-limit 10"]
    # the serve extra is part of the test extra, so the test install has it
    try:
        import tomllib
    except ImportError:       # Python 3.10
        import tomli as tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert set(extras["serve"]) <= set(extras["test"])
    exe = Path(sys.executable).with_name("rodopt")
    opened = tmp_path / "opened.txt"
    opener = tmp_path / "opener.sh"
    opener.write_text(f'#!/bin/sh\necho "$1" > {opened}\n')
    opener.chmod(0o755)
    for command in commands[1:]:
        port = free_port()
        args = command.split()[1:] + ([] if "--port" in command else ["--port", "8000"])
        args[args.index("--port") + 1] = str(port)
        proc = subprocess.Popen([str(exe), *args], stderr=subprocess.PIPE, text=True,
                                env=dict(os.environ, BROWSER=str(opener)))
        try:
            assert proc.stderr.readline() == f"rodopt serve: http://127.0.0.1:{port}/ (Ctrl-C stops)\n"
            if "--open" in command:
                # the opener runs in a thread of the server, after a delay: wait for the
                # whole line (the file exists, empty, before `echo` writes to it)
                deadline = time.monotonic() + 60
                seen = ""
                while time.monotonic() < deadline and not seen.endswith("\n"):
                    seen = opened.read_text() if opened.exists() else ""
                    time.sleep(0.05)
                assert seen.strip() == f"http://127.0.0.1:{port}/"
        finally:
            proc.terminate()
            proc.wait(15)
            proc.stderr.close()


def test_browser_section_material_and_tolerance_fit(page):
    set_input(page, "material-mode", "section")
    set_input(page, "fit-mode", "tolerance")
    set_input(page, "tolerance", 0.0005)
    draw(page, stroke(120, seed=11))
    s = wait(page, after_pen_up, "the section and tolerance result")
    r = s["result"]
    assert s["body"]["material"] == {"g": 9.81, "young": 3e9, "radius": 0.003, "density": 1150}
    assert r["material"]["section"] == {"young": 3e9, "radius": 0.003, "density": 1150}
    assert r["material"]["EI"] == pytest.approx(3e9 * math.pi * 0.003 ** 4 / 4, rel=1e-12)
    assert "segments" not in s["body"]["fit"] and r["fit"]["max_error"] <= 0.0005
    assert page.find_element("id", "EI").is_displayed() is False
    set_input(page, "material-mode", "stiffness")
    set_input(page, "fit-mode", "segments")


def test_simulate_fuzz_answers_frames_or_one_line(client):
    """120 random animate tables (valid, out of range, wrong types): every answer is 200 with
    duration * fps + 1 frames that start on the equilibrium, or a 4xx naming the field."""
    rng = np.random.default_rng(12)
    values = [0, -1, 0.05, 0.1, 0.2, 1e9, float("nan"), "x", None, True, [1, 2], {"a": 1}]
    keys = ["duration", "fps", "pull", "until", "damping", "bogus"]
    base = body(segments=8)
    equilibrium = None
    statuses = []
    for _ in range(120):
        animate = {"duration": 0.1, "fps": 10}
        for key in rng.choice(keys, size=rng.integers(0, 3), replace=False):
            animate[str(key)] = values[rng.integers(len(values))]
        if rng.random() < 0.2:
            animate["pull"] = [float(rng.normal()), float(rng.normal())]
        try:
            payload = json.dumps(dict(base, animate=animate), allow_nan=True)
        except (TypeError, ValueError):
            continue
        r = client.post("/api/simulate", content=payload.encode(), headers=JSON)
        statuses.append(r.status_code)
        if r.status_code == 200:
            answer = r.json()
            spec = answer["animate"]
            assert len(answer["t"]) == round(spec["duration"] * spec["fps"]) + 1
            if equilibrium is None:
                solved = client.post("/api/solve", json=base).json()
                equilibrium = np.array(solved["equilibrium"]["nodes"])
            np.testing.assert_allclose(answer["nodes"][0], equilibrium, rtol=0, atol=1e-12)
        else:
            assert 400 <= r.status_code < 500, r.text
            message = check_error(r.status_code, r.text)
            assert "[animate]" in message or message.startswith("body:") or r.status_code == 413
    assert statuses.count(200) >= 20 and sum(400 <= c < 500 for c in statuses) >= 20
    assert client.get("/").status_code == 200
