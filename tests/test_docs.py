"""The code in README.md runs as written, and the docs name modules that exist."""

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _python_blocks(path):
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


def test_readme_python_blocks_run(monkeypatch):
    monkeypatch.chdir(ROOT)
    blocks = _python_blocks(ROOT / "README.md")
    assert blocks, "README.md has no python block"
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {"__name__": "readme"})


def test_readme_inline_api_lines_run(monkeypatch):
    """The inline lines of README's API paragraph: solve a scene, draw its overview."""
    monkeypatch.chdir(ROOT)
    import rodopt

    text = (ROOT / "README.md").read_text()
    assert "rodopt.plot.overview(run.result)" in text
    run = rodopt.solve_scene("models/straight.toml")
    figure = rodopt.plot.overview(run.result)
    assert figure.axes


@pytest.mark.parametrize("doc", sorted(p.name for p in (ROOT / "docs").glob("*.md")) + ["README.md"])
def test_docs_name_modules_that_exist(doc):
    path = ROOT / "docs" / doc if doc != "README.md" else ROOT / doc
    names = set(re.findall(r"`(rodopt(?:\.[a-z_]+)+)", path.read_text()))
    missing = []
    for name in sorted(names):
        parts = name.split(".")
        # the longest importable prefix, then attributes
        for cut in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:cut]))
            except ImportError:
                continue
            try:
                for attr in parts[cut:]:
                    obj = getattr(obj, attr)
            except AttributeError:
                missing.append(name)
            break
        else:
            missing.append(name)
    assert not missing, f"{doc} names {missing}"
