"""Drop known harmless lines that CasADi's C++ code writes through ``sys.stdout``/``sys.stderr``.

CasADi's Python bindings route its C++ output (and that of the solvers it
wraps) through Python's ``sys`` streams, in pieces; lines are buffered so that
whole lines can be matched. Everything else passes through unchanged.
"""

import sys

__all__ = ["LineFilter"]


class LineFilter:
    """Context manager replacing ``sys.<name>`` by a filter dropping lines that contain ``noise``.

    Parameters
    ----------
    name : {"stdout", "stderr"}
    noise : tuple of str
        A line containing any of these is dropped.
    drop_blank : bool
        Also drop empty lines (banners are framed by them).
    """

    def __init__(self, name, noise, drop_blank=False):
        self._name, self._noise, self._drop_blank = name, tuple(noise), drop_blank
        self._stream, self._buffer = None, ""

    def _keep(self, line):
        if self._drop_blank and not line.strip():
            return False
        return not any(n in line for n in self._noise)

    def write(self, text):
        self._buffer += text
        *lines, self._buffer = self._buffer.split("\n")
        for line in lines:
            if self._keep(line):
                self._stream.write(line + "\n")
        return len(text)

    def flush(self):
        self._stream.flush()

    def __enter__(self):
        self._stream = getattr(sys, self._name)
        setattr(sys, self._name, self)
        return self

    def __exit__(self, *exc):
        setattr(sys, self._name, self._stream)
        # what is left (a last line, or whole lines when an interrupt cut a write short)
        *lines, last = self._buffer.split("\n")
        self._buffer = ""
        for line in lines:
            if self._keep(line):
                self._stream.write(line + "\n")
        if last and self._keep(last):
            self._stream.write(last)
        return False
