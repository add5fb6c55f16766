"""``rodopt serve``: the drawing page and its solve API, on a local web server.

Data flow::

    browser (static/index.html, app.js)  --POST /api/solve (scene tables as JSON)-->
      app.py      limits (1 MiB, 20,000 points, 2,000 arcs), content type, JSON,
                  latest-request-wins per page (client id + sequence number)
      workers.py  a pool of solver processes, each with a time limit
      solve.py    body -> Scene (rodopt.io.scene.parse_scene, no file paths)
                  -> rodopt.io.pipeline.solve_scene -> the dict of result.json

Needs the ``serve`` extra (Starlette and uvicorn); ``import rodopt`` does not
import this package. The API is documented in ``docs/serve.md``.
"""
