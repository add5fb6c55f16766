"""A TOML table of a scene file, with typed getters whose errors name the file and field."""

import math
import numbers

import numpy as np

from .. import _validate as V
from ..errors import SceneError

__all__ = ["Table"]


class Table:
    """One TOML table of a scene, with typed getters that name file and field."""

    def __init__(self, source, name, data, allowed):
        self.source, self.name, self.data = source, name, dict(data)
        for key in self.data:
            if key not in allowed:
                raise self.error(key, f"unknown key{V.did_you_mean(key, allowed)} "
                                      f"(expected one of {', '.join(allowed)})")

    def where(self, key=None):
        return f"[{self.name}]" + (f".{key}" if key is not None else "")

    def error(self, key, text):
        return SceneError(f"{self.source}: {self.where(key)}: {text}")

    def expected(self, key, what, value):
        return self.error(key, f"expected {what}, got {V.short(value, 60)}")

    def has(self, key):
        return key in self.data

    def real(self, key, default=None, *, positive=False, nonnegative=False, maximum=None,
             unit=""):
        if key not in self.data:
            return default
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise self.expected(key, "a number", value)
        value = float(value)
        if not math.isfinite(value):
            raise self.expected(key, "a finite number", value)
        if positive and value <= 0:
            raise self.expected(key, "a positive number", value)
        if nonnegative and value < 0:
            raise self.expected(key, "a non-negative number", value)
        if maximum is not None and value > maximum:
            raise self.expected(key, f"a number <= {maximum:g}{unit}", value)
        return value

    def integer(self, key, default=None, *, minimum=1, maximum=None):
        if key not in self.data:
            return default
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.expected(key, f"an integer >= {minimum}", value)
        if maximum is not None and value > maximum:
            raise self.expected(key, f"an integer <= {maximum}", value)
        return int(value)

    def boolean(self, key, default):
        if key not in self.data:
            return default
        value = self.data[key]
        if not isinstance(value, bool):
            raise self.expected(key, "true or false", value)
        return value

    def string(self, key, default=None, *, options=None):
        if key not in self.data:
            return default
        value = self.data[key]
        if not isinstance(value, str):
            raise self.expected(key, "a string", value)
        if options is not None and value not in options:
            raise self.error(key, f"expected one of {', '.join(repr(o) for o in options)}, "
                                  f"got {value!r}{V.did_you_mean(value, options)}")
        return value

    def strings(self, key, default, *, options):
        if key not in self.data:
            return default
        value = self.data[key]
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.expected(key, "a list of strings", value)
        for v in value:
            if v not in options:
                raise self.error(key, f"expected entries among {', '.join(repr(o) for o in options)}, "
                                      f"got {v!r}{V.did_you_mean(v, options)}")
        return tuple(dict.fromkeys(value))

    def bounds(self, key, unit):
        """``[lower, upper]`` with ``lower <= upper`` (the API's rule: equal bounds fix the
        value); infinities allowed, NaN not."""
        if key not in self.data:
            return None
        value = self.data[key]
        if (not isinstance(value, list) or len(value) != 2
                or any(isinstance(v, bool) or not isinstance(v, numbers.Real) for v in value)):
            raise self.expected(key, f"[lower, upper] in {unit}", value)
        lo, hi = float(value[0]), float(value[1])
        if math.isnan(lo) or math.isnan(hi):
            raise self.expected(key, "bounds that are not NaN", value)
        if not lo <= hi:
            raise self.expected(key, "lower <= upper", [lo, hi])
        return (lo, hi)

    def points(self, key, *, min_points):
        """An ``(n, 2)`` array of finite reals."""
        if key not in self.data:
            return None
        value = self.data[key]
        if (not isinstance(value, list)
                or not all(isinstance(p, list) and len(p) == 2 for p in value)
                or any(isinstance(c, bool) or not isinstance(c, numbers.Real)
                       for p in value for c in p)):
            raise self.expected(key, "a list of [x, y] pairs of numbers", value)
        arr = np.array(value, dtype=float).reshape(-1, 2)
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            i, j = bad[0]
            raise self.error(key, f"expected finite coordinates, got {arr[i, j]} "
                                  f"in point {i} ({'xy'[j]})")
        if arr.shape[0] < min_points:
            raise self.error(key, f"expected at least {min_points} points, got {arr.shape[0]}")
        return arr

    def file(self, key, base):
        """A path relative to the scene file's folder, which must exist."""
        if key not in self.data:
            return None
        value = self.data[key]
        if not isinstance(value, str) or not value:
            raise self.expected(key, "a file name", value)
        path = (base / value)
        if not path.is_file():
            raise self.error(key, f"no such file {value!r} (looked for {path})")
        return path
