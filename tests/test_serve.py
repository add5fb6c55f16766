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
                              "time_limit": 30.0}
    assert info["play"] is False and info["play_reason"] == "needs dynamics (issue 12)"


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
    """A solver that does not converge: 422, one line (an NLP with one iteration allowed)."""
    from rodopt.serve.solve import status_of

    assert status_of(rodopt.SolverError("x")) == 422
    assert status_of(rodopt.InfeasibleError("x")) == 400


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
    s = Server()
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


def test_serve_prints_its_url_and_stops_cleanly():
    s = Server("--workers", "2")
    assert s.first_line.strip() == f"rodopt serve: http://127.0.0.1:{s.port}/ (Ctrl-C stops)"
    workers = children(s.proc.pid) if Path("/proc/self/stat").exists() else []
    code, rest = s.stop()
    # stopped like Ctrl-C: the command's "interrupted" line and status, no traceback
    assert code == 130 and rest == "rodopt: interrupted\n"
    for pid in workers:      # the solver processes went with it
        assert not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text().split()[2]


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
