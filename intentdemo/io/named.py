"""Arrays whose last axis is labelled: ``run.x["px"]``, ``run.u["human"]``, ``run.total_cost["human"]``.

A :class:`Named` array is an ordinary numpy array (numeric indexing, slicing and arithmetic work
and return plain arrays) whose last axis also answers to names: a name stands for one index (a
state, a player's cost) or a slice (a player's controls).
"""

from __future__ import annotations

import numpy as np


class Named(np.ndarray):
    """``a[name]`` = ``a[..., names[name]]``; every other operation gives a plain ndarray."""

    names: dict   #: name -> the index or slice of the last axis it stands for

    def __new__(cls, values, names):
        obj = np.asarray(values, dtype=float).view(cls)
        obj.names = dict(names) if isinstance(names, dict) else {n: k for k, n in enumerate(names)}
        return obj

    def __array_finalize__(self, obj):
        self.names = getattr(obj, "names", {})

    def __array_wrap__(self, array, context=None, return_scalar=False):
        out = np.asarray(array)
        return out[()] if return_scalar else out

    def __getitem__(self, key):
        plain = self.view(np.ndarray)
        if isinstance(key, str):
            if key not in self.names:
                raise KeyError(f"no '{key}' here (names: {', '.join(self.names)})")
            return plain[(slice(None),) * (self.ndim - 1) + (self.names[key],)]
        return plain[key]

    def __reduce__(self):
        return Named, (self.view(np.ndarray).copy(), self.names)

    def __repr__(self):
        return f"Named({self.view(np.ndarray)!r}, names={list(self.names)})"
