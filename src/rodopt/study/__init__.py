"""Scripted studies: sources of sketches times a parameter grid, one table.

Data flow::

    STUDY.toml          spec.load_study     -> StudySpec (sources, grid), validated
      -> sketches       sources.load_source -> Sketch (Hershey strokes, scenes, CSV/SVG)
      -> cases          runner.Study.cases  -> Case (inputs, key = hash + version)
      -> chunks         runner              -> serial, process pool, or Dask cluster
      -> rows           case.run_case       -> one flat dict per case, never raising
      -> table          table               -> parts per chunk, table.parquet + table.csv
      -> pictures       plots               -> output against input, gallery

``rodopt study STUDY.toml --out DIR`` (``rodopt.cli``) and
:func:`run_study` / :class:`Study` from Python run the same code. pyarrow,
dask, tqdm and matplotlib are imported only when a study runs or draws.
"""

from .runner import Case, Study, StudyResult, run_study
from .spec import StudySpec, load_study, parse_study

__all__ = ["Study", "StudyResult", "StudySpec", "Case", "run_study", "load_study",
           "parse_study"]
