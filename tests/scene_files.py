"""A small scene file for the command-line tests (test_cli, test_reliability), and the
command line run in-process."""

from pathlib import Path

from rodopt.cli import main

#: The sketch of the small scene: five points of a gentle arch, 0.4 m long.
POINTS = "points = [[0, 0], [0.1, 0.02], [0.2, 0.03], [0.3, 0.02], [0.4, -0.01]]"
TEMPLATE = """
{header}
[sketch]
{sketch}
[fit]
segments = 4
[material]
EI = 0.5
rhoS = 0.2
{extra}
"""


def scene_text(name="rod", sketch=POINTS, extra="", description=None):
    """The scene's TOML: ``name`` (None: no name line), the sketch table's body, ``extra``
    tables appended."""
    header = [f'name = "{name}"'] if name else []
    if description is not None:
        header.append(f'description = "{description}"')
    return TEMPLATE.format(header="\n".join(header), sketch=sketch, extra=extra)


def write_scene(folder, file="rod.toml", text=None, **fields):
    """Write :func:`scene_text` (or ``text``) to ``folder / file``; returns the path."""
    path = Path(folder) / file
    path.write_text(text if text is not None else scene_text(**fields), encoding="utf-8")
    return path


def run(argv, capsys):
    """``rodopt`` in-process: ``(exit code, stdout, stderr)``."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err
