"""Scenes in motion: the [animate] table, rodopt solve's motion outputs, animations."""

import json

import numpy as np
import pytest

import rodopt
from rodopt.dynamics.animate import energy_figure, write_animation
from rodopt.io.scene import parse_scene

CURL = [[0.0, 0.0], [0.1, -0.02], [0.18, -0.07], [0.24, -0.14], [0.27, -0.22],
        [0.26, -0.30], [0.21, -0.36], [0.14, -0.38]]


def _scene(animate, **extra):
    data = {"name": "moving", "sketch": {"points": CURL}, "fit": {"segments": 7},
            "material": {"EI": 0.05, "rhoS": 0.1}, "animate": animate}
    data.update(extra)
    return parse_scene(data, "moving.toml", folder=".")


@pytest.mark.parametrize("animate, match", [
    ({"duraton": 1.0}, r"\[animate\].*duraton"),
    ({"pull": [1.0]}, "pull: expected a tip force"),
    ({"pull": [1.0, float("nan")]}, "pull: expected a tip force"),
    ({"perturbation": "shake", "pull": [0.0, -1.0]}, "pull: only allowed with perturbation"),
    ({"amplitude": 0.01}, "amplitude: only allowed with perturbation = \"shake\""),
    ({"perturbation": "kick"}, "perturbation"),
    ({"integrator": "rk4"}, "integrator"),
    ({"duration": 1.0, "dt": 2.0}, "dt: expected at most the duration"),
    ({"duration": -1.0}, "duration"),
    ({"fps": 0}, "fps"),
])
def test_bad_animate_tables_are_named(animate, match):
    with pytest.raises(rodopt.SceneError, match=match):
        _scene(animate)


def test_a_held_rod_does_not_move_and_its_outputs_are_written(tmp_path):
    scene = _scene({"perturbation": "none", "duration": 1.0, "fps": 10})
    result = rodopt.run_scene(scene, tmp_path)
    folder = tmp_path / "moving"
    for name in ("trajectory.npz", "energy.png", "animation.gif", "result.json"):
        assert (folder / name).is_file(), name
    saved = json.loads((folder / "result.json").read_text())
    assert {"trajectory.npz", "energy.png", "animation.gif"} <= set(saved["outputs"])
    anim = result["animation"]
    length = float(np.sum(result["lengths"]))
    assert anim["max_deviation"] < 1e-9 * length
    data = np.load(folder / "trajectory.npz")
    assert data["nodes"].shape == (anim["steps"] + 1, 8, 2)
    np.testing.assert_allclose(data["nodes"][0], rodopt.ArcSpline.from_dict(
        result["equilibrium"]).nodes(), rtol=0, atol=1e-15)
    from PIL import Image

    with Image.open(folder / "animation.gif") as gif:
        assert gif.n_frames == 11


@pytest.mark.parametrize("perturbation", ["pull", "shake", "release"])
def test_perturbations_move_the_rod_and_it_comes_back(perturbation):
    scene = _scene({"perturbation": perturbation, "duration": 6.0, "damping": 0.6,
                    "integrator": "euler"})
    run = rodopt.solve_scene(scene)
    anim = run.result["animation"]
    assert anim["max_deviation"] > 1e-3
    assert anim["final_deviation"] < 1e-4 * anim["max_deviation"]
    if perturbation == "shake":
        assert np.ptp(run.trajectory.origin[:, 0]) > 0.01


def test_rodopt_solve_animates_a_shipped_scene(models_dir, tmp_path):
    from rodopt.cli import main

    assert main(["solve", str(models_dir / "tail-pull.toml"), "--out", str(tmp_path), "-q"]) == 0
    saved = json.loads((tmp_path / "tail-pull" / "result.json").read_text())
    assert saved["animation"]["perturbation"] == "pull"
    # the midpoint rule keeps the stiff modes of the release ringing, at ~1e-3 of the pull
    assert saved["animation"]["final_deviation"] < 1e-2 * saved["animation"]["max_deviation"]


def test_side_by_side_animation_and_energy_plot(tmp_path):
    spline = rodopt.ArcSpline(np.full(10, 0.1), np.full(10, 1.5), theta0=-0.5)
    mat = rodopt.Material(EI=0.2, rhoS=0.3)
    stable = rodopt.inverse_statics(spline, mat)
    held = rodopt.simulate(stable, duration=0.5)
    pulled = rodopt.simulate(stable, duration=0.5, tip_force=(0.0, -1.0))
    frames = write_animation([held, pulled], tmp_path / "two.gif", fps=10,
                             titles=["held", "pulled"], sketch=spline)
    assert frames == 6
    from PIL import Image

    with Image.open(tmp_path / "two.gif") as gif:
        assert gif.n_frames == 6 and gif.size[0] > 1.8 * gif.size[1]
    fig = energy_figure(pulled)
    assert len(fig.axes[0].lines) == 3
    with pytest.raises(rodopt.InputError, match="expected a .gif or .mp4"):
        write_animation(held, tmp_path / "x.png")
