"""Fuzzing: random API arguments, scene files and sketch bytes.

The property everywhere: a typed rodopt error whose message is one line naming the
field, or a result that passes the project's own checks (finite, inside the bounds,
an equilibrium, a stability flag that agrees with the eigenvalue); never another
exception, a NaN in result.json or a half-written folder.

Bounded in time: the default profile runs a few dozen examples per test (the case
counts are printed at the end of the run with ``-s``); ``HYPOTHESIS_PROFILE=long``
runs thousands (the bench profile).
"""

import json
import math
import os
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import rodopt
from rodopt.cli import main

# the default profile does not shrink (a failure prints its seed; rerun it with the
# long profile to shrink): a shrink of a slow case can take minutes
settings.register_profile("default", max_examples=40, deadline=None,
                          phases=[Phase.explicit, Phase.reuse, Phase.generate],
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.function_scoped_fixture])
settings.register_profile("long", max_examples=2000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.function_scoped_fixture])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

# warnings from numpy or CasADi that reach the user are defects too
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

COUNTS = {}


def count(name):
    COUNTS[name] = COUNTS.get(name, 0) + 1


@pytest.fixture(scope="module", autouse=True)
def report_counts():
    yield
    print("\nfuzz cases: " + ", ".join(f"{k} {v}" for k, v in sorted(COUNTS.items())))


def one_line_naming_a_field(exc):
    text = str(exc)
    assert "\n" not in text.strip(), text
    assert ":" in text, text          # "field: expected ..., got ..."
    assert "Traceback" not in text


# -- values ------------------------------------------------------------------------

nasty_floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, 5e-324, 1e-12, 1.0, -1.0]),
    st.floats(min_value=-10.0, max_value=10.0))
positive = st.floats(min_value=1e-6, max_value=1e3)
scalar_or_none = st.one_of(st.none(), nasty_floats)


@st.composite
def arrays(draw, n, elements=nasty_floats):
    kind = draw(st.sampled_from(["list", "array", "scalar", "wrong-length", "strings", "bools"]))
    if kind == "scalar":
        return draw(elements)
    if kind == "wrong-length":
        return [draw(elements) for _ in range(draw(st.integers(0, n + 2)))]
    if kind == "strings":
        return ["a"] * n
    if kind == "bools":
        return [True] * n
    values = [draw(elements) for _ in range(n)]
    return values if kind == "list" else np.array(values)


def check_result(res, mat, rest=None):
    assert np.all(np.isfinite(res.rest_curvatures))
    assert np.all(np.isfinite(res.equilibrium.nodes()))
    assert math.isfinite(res.residual)
    if res.stable is not None:
        assert res.stable == (res.min_eigenvalue > 0) or abs(res.min_eigenvalue) < 1e-9 * mat.EI
    if rest is not None:
        lo, hi = rest
        L = res.equilibrium.length
        allow = 1e-12 * max(1.0 / L, abs(lo), abs(hi))
        assert np.all(res.rest_curvatures >= lo - allow)
        assert np.all(res.rest_curvatures <= hi + allow)
    json.dumps(res.to_dict(), allow_nan=False)


# -- API -----------------------------------------------------------------------------

@given(n=st.integers(1, 12), data=st.data())
def test_inverse_statics_on_random_arguments(n, data):
    count("inverse_statics")
    lengths = data.draw(arrays(n, st.one_of(positive, nasty_floats)), label="lengths")
    curvatures = data.draw(arrays(n), label="curvatures")
    try:
        spline = rodopt.ArcSpline(lengths, curvatures, theta0=data.draw(nasty_floats))
        mat = rodopt.Material(EI=data.draw(st.one_of(positive, nasty_floats)),
                              rhoS=data.draw(st.one_of(positive, nasty_floats)),
                              g=data.draw(st.sampled_from([9.81, 0.0, 1e3])))
    except rodopt.RodoptError as exc:
        one_line_naming_a_field(exc)
        return
    rest = data.draw(st.one_of(st.none(), st.tuples(scalar_or_none, scalar_or_none),
                               st.just("bad")), label="rest")
    kwargs = dict(rest_curvature_bounds=rest,
                  stability=data.draw(st.sampled_from(["check", "enforce", "any", "bogus"])),
                  method=data.draw(st.sampled_from(["auto", "closed-form", "nlp-angles",
                                                    "nlp-reduced"])))
    try:
        res = rodopt.inverse_statics(spline, mat, **kwargs)
    except rodopt.RodoptError as exc:
        one_line_naming_a_field(exc)
        return
    clean = None
    if isinstance(rest, tuple) and all(v is None or math.isfinite(v) for v in rest):
        clean = (-math.inf if rest[0] is None else rest[0], math.inf if rest[1] is None else rest[1])
    check_result(res, mat, clean)
    if kwargs["method"] == "auto" and clean is not None and kwargs["stability"] == "check" \
            and res.stats.get("bounded"):
        assert res.stable                       # bounded default answers are stable


@given(m=st.integers(0, 30), data=st.data())
def test_fit_arcs_on_random_points(m, data):
    count("fit_arcs")
    points = data.draw(st.one_of(
        st.lists(st.tuples(nasty_floats, nasty_floats), min_size=m, max_size=m),
        st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=m, max_size=m)))
    segments = data.draw(st.one_of(st.none(), st.integers(-1, 20)))
    tolerance = None if segments is not None else data.draw(st.one_of(st.none(), positive))
    try:
        fit = rodopt.fit_arcs(points, segments=segments, tolerance=tolerance)
    except rodopt.RodoptError as exc:
        one_line_naming_a_field(exc)
        return
    assert np.all(np.isfinite(fit.spline.nodes()))
    assert math.isfinite(fit.max_error) and math.isfinite(fit.rms_error)


def check_loader(loader, path, data):
    """``loader(path)`` of a file holding ``data``: one clean error line, or finite (M, 2) points."""
    path.write_bytes(data)
    try:
        points = loader(path)
    except rodopt.RodoptError as exc:
        one_line_naming_a_field(exc)
        return
    assert points.ndim == 2 and points.shape[1] == 2 and np.all(np.isfinite(points))


@given(blob=st.binary(max_size=400))
def test_load_csv_on_random_bytes(tmp_path_factory, blob):
    count("load_csv bytes")
    check_loader(rodopt.load_csv, tmp_path_factory.mktemp("csv") / "s.csv", blob)


@given(text=st.text(alphabet=string.digits + " ,;.-e\n#x", max_size=300))
def test_load_csv_on_random_numeric_text(tmp_path_factory, text):
    count("load_csv text")
    check_loader(rodopt.load_csv, tmp_path_factory.mktemp("csv") / "s.csv", text.encode())


@given(blob=st.one_of(st.binary(max_size=300), st.text(max_size=300).map(str.encode),
                      st.sampled_from([b"<svg/>", b'<svg><path d="M 0 0 L 1 1"/></svg>',
                                       b'<svg><path d="M 0 0 C 1 1"/></svg>',
                                       b'<svg><path d="M nan 0 L 1 1"/></svg>'])))
def test_load_svg_on_random_bytes(tmp_path_factory, blob):
    pytest.importorskip("svgpathtools")
    count("load_svg bytes")
    check_loader(rodopt.load_svg, tmp_path_factory.mktemp("svg") / "s.svg", blob)


# -- scene files through the command line --------------------------------------------

toml_values = st.one_of(
    st.integers(-5, 50), st.floats(allow_nan=False, allow_infinity=True, width=32),
    st.booleans(), st.text(alphabet=string.ascii_letters + "-_", max_size=8),
    st.lists(st.floats(-2, 2), max_size=4),
    st.lists(st.lists(st.floats(-2, 2), min_size=2, max_size=2), max_size=6))
KEYS = {
    "fit": ["segments", "tolerance", "method", "max_curvature", "min_length", "corner_angle",
            "smoothing", "bogus"],
    "material": ["EI", "rhoS", "g", "young", "radius", "density", "bogus"],
    "statics": ["rest_curvature_bounds", "curvature_bounds", "stability", "stiffness", "method",
                "stability_margin", "bogus"],
    "verify": ["forward", "tolerance", "start"],
    "output": ["plots", "formats", "dpi"],
}


def toml_literal(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "inf" if value == math.inf else "-inf" if value == -math.inf else repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)
    return str(value)


@st.composite
def scene_text(draw):
    lines = ['name = "fuzz"', "[sketch]"]
    if draw(st.booleans()):
        lines.append("points = [[0, 0], [0.1, 0.02], [0.2, 0.03], [0.3, 0.02], [0.4, -0.01]]")
    else:
        lines.append(f"points = {toml_literal(draw(toml_values))}")
    lines += ["[fit]", "segments = 4", "[material]", "EI = 0.5", "rhoS = 0.2"]
    for table, keys in KEYS.items():
        chosen = draw(st.lists(st.sampled_from(keys), unique=True, max_size=3))
        if not chosen and table not in ("fit", "material"):
            continue
        body = {k: toml_literal(draw(toml_values)) for k in chosen}
        if table in ("fit", "material"):          # already opened: append to it
            index = lines.index(f"[{table}]") + 1
            for k, v in body.items():
                if not any(line.startswith(f"{k} =") for line in lines):
                    lines.insert(index, f"{k} = {v}")
        else:
            lines.append(f"[{table}]")
            lines += [f"{k} = {v}" for k, v in body.items()]
    text = "\n".join(lines) + "\n"
    if draw(st.integers(0, 9)) == 0:       # now and then, broken TOML
        cut = draw(st.integers(0, len(text)))
        text = text[:cut] + draw(st.sampled_from(["[", "= =", '"', "\x00", "]]"])) + text[cut:]
    return text


@given(text=scene_text())
def test_scene_files_never_crash_the_command(tmp_path_factory, text, capsys):
    count("scene files")
    folder = tmp_path_factory.mktemp("scene")
    path = folder / "fuzz.toml"
    path.write_text(text, encoding="utf-8")
    out = folder / "out"
    code = main(["solve", str(path), "--out", str(out), "--quiet", "--no-plots"])
    _, err = capsys.readouterr()
    assert code in (0, 2, 3), (code, err)
    if code:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("rodopt: error: "), err
        assert not out.exists() or not any(out.iterdir())
    else:
        result = json.loads((out / "fuzz" / "result.json").read_text(),
                            parse_constant=lambda c: pytest.fail(f"{c} in result.json"))
        assert np.all(np.isfinite(result["rest_curvatures"]))
        assert not [p for p in out.iterdir() if p.suffix in (".tmp", ".old")]
