"""Scene files: parsing, defaults, and one precise message per kind of mistake."""

import math

import numpy as np
import pytest

import rodopt
from rodopt import SceneError, load_scene
from rodopt.io.scene import PLOTS, parse_scene


MINIMAL = """
[sketch]
points = [[0, 0], [1, 0.5], [2, 0.6]]
[material]
EI = 1.0
rhoS = 0.1
[fit]
segments = 2
"""


def write(tmp_path, text, name="scene.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(tmp_path, text, name="scene.toml"):
    with pytest.raises(SceneError) as info:
        load_scene(write(tmp_path, text, name))
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(tmp_path / name) + ": ")
    return message


def test_minimal_scene_defaults(tmp_path):
    scene = load_scene(write(tmp_path, MINIMAL, "my-rod.toml"))
    assert scene.name == "my-rod"
    assert scene.sketch.points.shape == (3, 2)
    assert scene.sketch.scale == 1.0 and not scene.sketch.flip_y and not scene.sketch.reverse
    assert scene.fit.segments == 2 and scene.fit.method == "auto"
    assert scene.material.EI == 1.0 and scene.material.rhoS == 0.1 and scene.material.g == 9.81
    assert scene.statics.stability == "check" and scene.statics.stiffness == "given"
    assert not scene.statics.bounded
    assert scene.verify is None
    assert scene.output.plots == PLOTS and scene.output.formats == ("png",)


def test_scene_is_frozen(tmp_path):
    scene = load_scene(write(tmp_path, MINIMAL))
    with pytest.raises(AttributeError):
        scene.name = "other"
    with pytest.raises(AttributeError):
        scene.material.EI = 2.0


def test_section_material(tmp_path):
    text = MINIMAL.replace("EI = 1.0\nrhoS = 0.1", "young = 2e11\nradius = 0.01\ndensity = 7850")
    m = load_scene(write(tmp_path, text)).material
    assert math.isclose(m.EI, 2e11 * math.pi * 0.01**4 / 4, rel_tol=1e-15)
    assert math.isclose(m.rhoS, 7850 * math.pi * 0.01**2, rel_tol=1e-15)
    assert m.section == {"young": 2e11, "radius": 0.01, "density": 7850.0}


def test_verify_table_presence_requests_forward_solve(tmp_path):
    scene = load_scene(write(tmp_path, MINIMAL + "[verify]\n"))
    assert scene.verify is not None and scene.verify.forward


def test_relative_paths_resolve_against_scene_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "pts.csv").write_text("x,y\n0,0\n1,1\n")
    text = "[sketch]\nfile = \"sub/pts.csv\"\n[material]\nEI = 1\nrhoS = 1\n"  # N from the file
    scene = load_scene(write(tmp_path, text))
    assert scene.sketch.file == tmp_path / "sub" / "pts.csv"


def test_softest_allows_missing_EI(tmp_path):
    text = MINIMAL.replace("EI = 1.0\n", "") + "[statics]\nstiffness = \"softest\"\n"
    assert load_scene(write(tmp_path, text)).material.EI is None


def test_shipped_scenes_load(shipped_scene):
    scene = load_scene(shipped_scene)
    assert scene.name == shipped_scene.stem
    assert scene.description


# -- one message per mistake: file, field, problem -----------------------------------------


BAD = [
    ("malformed", "[sketch\npoints = 1", "invalid TOML"),
    ("unknown key", MINIMAL + "segmnets = 4\n",
     "[fit].segmnets: unknown key; did you mean 'segments'?"),
    ("unknown table", MINIMAL + "[statix]\nstability = \"check\"\n",
     "[statix]: unknown table; did you mean 'statics'?"),
    ("nan point", MINIMAL.replace("[1, 0.5]", "[1, nan]"),
     "[sketch].points: expected finite coordinates, got nan in point 1 (y)"),
    ("one point", MINIMAL.replace("[[0, 0], [1, 0.5], [2, 0.6]]", "[[0, 0]]"),
     "[sketch].points: expected at least 2 points, got 1"),
    ("missing file", MINIMAL.replace("points = [[0, 0], [1, 0.5], [2, 0.6]]", "file = \"nope.csv\""),
     "[sketch].file: no such file 'nope.csv'"),
    ("negative EI", MINIMAL.replace("EI = 1.0", "EI = -1.0"),
     "[material].EI: expected a positive number, got -1.0"),
    ("inverted bounds", MINIMAL + "[statics]\nrest_curvature_bounds = [5, -5]\n",
     "[statics].rest_curvature_bounds: expected lower <= upper, got [5.0, -5.0]"),
    ("bad choice", MINIMAL + "[statics]\nstability = \"enforced\"\n",
     "[statics].stability: expected one of 'check', 'enforce', 'any', 'none', got 'enforced'; "
     "did you mean 'enforce'?"),
    ("no source", "[sketch]\nscale = 2\n[material]\nEI = 1\nrhoS = 1\n",
     "[sketch]: expected exactly one of points, file, svg, got none"),
    ("two sources", MINIMAL.replace("[sketch]\n", "[sketch]\nsvg = \"a.svg\"\n"),
     "[sketch]: expected exactly one of points, file, svg, got points and svg"),
    ("no material", "[sketch]\npoints = [[0, 0], [1, 1]]\n", "[material]: missing table"),
    ("no segments", MINIMAL.replace("segments = 2\n", ""),
     "[fit]: expected segments or tolerance, got neither"),
    ("segments with tangents", MINIMAL.replace("[sketch]\n", "[sketch]\ntangents = [[1, 0], [1, 0], [1, 0]]\n")
     .replace("segments = 2", "segments = 5"),
     "[fit].segments: expected 2 with [sketch].tangents (the points are the gates), got 5"),
    ("missing EI", MINIMAL.replace("EI = 1.0\n", ""),
     "[material].EI: missing (required unless [statics].stiffness = \"softest\")"),
    ("mixed material", MINIMAL.replace("EI = 1.0", "EI = 1.0\nyoung = 1e9"),
     "[material]: expected EI and rhoS, or young, radius and density, got EI and rhoS and young"),
    ("segments and tolerance", MINIMAL + "tolerance = 0.1\n",
     "[fit]: expected segments or tolerance, got both"),
    ("zero segments", MINIMAL.replace("segments = 2", "segments = 0"),
     "[fit].segments: expected an integer >= 1, got 0"),
    ("string scale", MINIMAL.replace("[sketch]\n", "[sketch]\nscale = \"mm\"\n"),
     "[sketch].scale: expected a number, got 'mm'"),
    ("tangent count", MINIMAL.replace("[sketch]\n", "[sketch]\ntangents = [[1, 0]]\n"),
     "[sketch].tangents: expected one tangent per point (3), got 1"),
    ("unknown plot", MINIMAL + "[output]\nplots = [\"overveiw\"]\n",
     "[output].plots: expected entries among 'overview', 'curvature', 'stability', "
     "got 'overveiw'; did you mean 'overview'?"),
    ("stability plot without stability", MINIMAL + "[statics]\nstability = \"none\"\n"
     "[output]\nplots = [\"stability\"]\n", "[output].plots: 'stability' needs"),
    ("bad name", "name = \"a/b\"\n" + MINIMAL, "name: expected letters, digits"),
    ("table as key", "sketch = 3\n" + MINIMAL.replace("[sketch]\npoints = [[0, 0], [1, 0.5], [2, 0.6]]\n", ""),
     "[sketch]: expected a table, got 3"),
]


@pytest.mark.parametrize("text,expected", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_scene_message(tmp_path, text, expected):
    assert expected in error_of(tmp_path, text)


def test_malformed_toml_names_line(tmp_path):
    message = error_of(tmp_path, "[sketch\npoints = 1")
    assert "line 1" in message


def test_missing_scene_file(tmp_path):
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene(tmp_path / "absent.toml")


def test_parse_scene_from_dict(tmp_path):
    data = {"sketch": {"points": [[0, 0], [1, 1]]}, "material": {"EI": 1, "rhoS": 1},
            "fit": {"segments": 1}}
    scene = parse_scene(data, "inline", folder=tmp_path)
    assert scene.name == "inline"
    np.testing.assert_array_equal(scene.sketch.points, [[0, 0], [1, 1]])


# -- the scene's choices and limits are the library's ---------------------------------------


def test_method_lists_match_the_library():
    from rodopt.fit import arcs as fitting
    from rodopt.io import scene
    from rodopt.statics import formulations as nlp

    assert scene.FIT_METHODS == fitting.METHODS
    assert set(scene.STATICS_METHODS) == {"auto"} | {m.value for m in nlp.Method}


def test_scene_segment_cap_is_the_fitter_default():
    from rodopt.io.scene import MAX_SEGMENTS

    assert MAX_SEGMENTS == rodopt.FitOptions().max_segments
