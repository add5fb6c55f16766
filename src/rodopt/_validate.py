"""Input validation shared by the public entry points.

Each helper returns a cleaned copy (float64, contiguous) or raises
:class:`rodopt.errors.InputError` naming the field and the value.
"""

import math
import numbers

import numpy as np

from .errors import InputError

__all__ = ["real_array", "real_scalar", "integer", "has_bool", "point2", "finite_pair", "choice",
           "short",
           "did_you_mean", "scales"]


def short(value, width=80):
    """``repr(value)``, cut to ``width`` characters."""
    text = repr(value)
    return text if len(text) <= width else text[:width - 3] + "..."


def did_you_mean(word, options):
    """``"; did you mean 'x'?"`` for the option closest to ``word``, else ``""``."""
    import difflib

    close = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def real_array(name, value, *, ndim=1, shape=None, min_size=0, positive=False,
               nonnegative=False):
    """Return ``value`` as a finite float64 array, or raise InputError."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an array of real numbers, got {short(value)}") from None
    if has_bool(value):
        raise InputError(f"{name}: expected an array of real numbers, got booleans {short(value)}")
    if arr.ndim != ndim:
        raise InputError(f"{name}: expected a {ndim}-d array, got shape {arr.shape}")
    if shape is not None:
        for want, got in zip(shape, arr.shape):
            if want is not None and want != got:
                raise InputError(f"{name}: expected shape {tuple(shape)}, got {arr.shape}")
    if arr.shape[0] < min_size:
        raise InputError(f"{name}: expected at least {min_size} entries, got {arr.shape[0]}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = np.argwhere(bad)[0]
        raise InputError(f"{name}: expected finite values, got {arr[tuple(idx)]} at index {tuple(int(i) for i in idx)}")
    if positive and (arr <= 0).any():
        idx = np.argwhere(arr <= 0)[0]
        raise InputError(f"{name}: expected positive values, got {arr[tuple(idx)]} at index {tuple(int(i) for i in idx)}")
    if nonnegative and (arr < 0).any():
        idx = np.argwhere(arr < 0)[0]
        raise InputError(f"{name}: expected non-negative values, got {arr[tuple(idx)]} at index {tuple(int(i) for i in idx)}")
    return np.ascontiguousarray(arr)


def has_bool(value):
    """True if ``value`` is a boolean array or a (nested) sequence holding a bool."""
    if isinstance(value, np.ndarray):
        return value.dtype == bool
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, (list, tuple)):
        return any(has_bool(v) for v in value)
    return False


def integer(name, value, *, minimum=1, maximum=None):
    """Return ``value`` as an int within ``[minimum, maximum]``, or raise InputError."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError(f"{name}: expected an integer >= {minimum}, got {short(value)}")
    if maximum is not None and value > maximum:
        raise InputError(f"{name}: expected an integer <= {maximum}, got {value}")
    return int(value)


def real_scalar(name, value, *, positive=False, nonnegative=False, allow_none=False):
    """Return ``value`` as a finite float, or raise InputError."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        if isinstance(value, np.ndarray) and value.shape == () and np.isrealobj(value):
            value = value.item()
        else:
            raise InputError(f"{name}: expected a real number, got {short(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{name}: expected a finite number, got {value}")
    if positive and value <= 0:
        raise InputError(f"{name}: expected a positive number, got {value}")
    if nonnegative and value < 0:
        raise InputError(f"{name}: expected a non-negative number, got {value}")
    return value


def point2(name, value):
    """Return a 2-vector of finite floats."""
    return real_array(name, value, ndim=1, shape=(2,))


def finite_pair(value):
    """``(a, b)`` as floats if ``value`` is a list of two finite real numbers (not
    booleans), else None: a ``[fx, fy]`` of a TOML or JSON document."""
    if not (isinstance(value, list) and len(value) == 2):
        return None
    if any(isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v)
           for v in value):
        return None
    return float(value[0]), float(value[1])


def choice(name, value, options):
    """Return ``value`` if it is one of ``options``, else raise with a hint."""
    if value in options:
        return value
    raise InputError(f"{name}: expected one of {', '.join(repr(o) for o in options)}, "
                     f"got {value!r}{did_you_mean(value, options)}")


#: Largest stiffness (EI / l_min, N m) and weight (q L^3, N m^2) scale rodopt
#: computes in: the stability pivots square them, and 1e152^2 is still finite.
SCALE_LIMIT = 1e152


def scales(lengths, EI, q):
    """InputError when ``EI/l_min``, ``q L^3`` or ``q L^3/EI`` exceeds :data:`SCALE_LIMIT`
    (EI None: only ``q L^3``)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        total = np.sum(lengths, dtype=np.float64)
        stiff = np.float64(EI if EI is not None else 0.0) / np.min(lengths)
        weight = np.float64(q) * total**3
        ratio = weight / np.float64(EI) if EI is not None else np.float64(0.0)
    if not (stiff <= SCALE_LIMIT and weight <= SCALE_LIMIT):
        raise InputError(
            f"lengths, material: the stiffness scale EI/l_min = {stiff:.3g} N m and the weight "
            f"scale q L^3 = {weight:.3g} N m^2 (L = {total:.3g} m) must stay below {SCALE_LIMIT:.0e} "
            "to be computed in float64; give lengths, EI and rhoS in other units")
    if not ratio <= SCALE_LIMIT:
        raise InputError(
            f"material: the weight-to-stiffness ratio q L^3/EI = {ratio:.3g} "
            f"(q L^3 = {weight:.3g} N m^2, EI = {EI:.3g} N m^2) must stay below {SCALE_LIMIT:.0e}: "
            "the rest curvatures grow like q L^2/EI and overflow float64")
