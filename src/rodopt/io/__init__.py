"""Input and output: sketch files, scene files, and the pipeline that runs a scene."""

from .loaders import load_csv, load_svg, load_svg_path
from .pipeline import run_scene, solve_scene
from .scene import Scene, load_scene

__all__ = ["load_csv", "load_svg", "load_svg_path", "Scene", "load_scene", "solve_scene",
           "run_scene"]
