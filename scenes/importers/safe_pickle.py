"""A restricted unpickler for scenario files from outside: it rebuilds builtin containers and numpy
arrays, and refuses every other global before anything is called.

Pickles execute whatever callable they name, so a bare ``pickle.load`` on a downloaded file runs
arbitrary code. ScenarioNet and NAVSIM/OpenScene pickles only ever name numpy's array reconstruction
helpers and a few builtins; anything else means the file is not what it claims to be.
"""

from __future__ import annotations

import io
import math
import pickle
from pathlib import Path

from navsim_lite.errors import SceneLogError

# (module, name) pairs a pickle may reference. numpy moved `core` to `_core` in 2.0; old files use both.
_NUMPY_GLOBALS = {
    (module, name)
    for module in ("numpy.core.multiarray", "numpy._core.multiarray")
    for name in ("_reconstruct", "scalar")
} | {("numpy", "ndarray"), ("numpy", "dtype")}
_BUILTIN_GLOBALS = {
    ("builtins", name)
    for name in ("dict", "list", "tuple", "set", "frozenset", "bytearray", "complex", "slice", "range")
} | {("collections", "OrderedDict"), ("_codecs", "encode")}
ALLOWED_GLOBALS = frozenset(_NUMPY_GLOBALS | _BUILTIN_GLOBALS)
# A pickle names callables with arguments of its choosing: `range(10**10)`, `bytearray(10**10)` or an array
# of shape (10**10,) take a few bytes to ask for and gigabytes to build. The callables that can allocate
# more than the file holds are bounded before they are called.
MAX_ELEMENTS = 1 << 27  # items of one range, bytes of one bytearray, elements of one array
MAX_ARRAY_BYTES = 1 << 30


class RestrictedUnpickler(pickle.Unpickler):
    """Unpickler that resolves only `ALLOWED_GLOBALS`; ``source`` names the file in errors."""

    def __init__(self, file, source: str):
        super().__init__(file)
        self.source = source

    def find_class(self, module: str, name: str):
        if (module, name) not in ALLOWED_GLOBALS:
            raise SceneLogError(
                self.source,
                "pickle global",
                f"{module}.{name} is not allowed (only builtins and numpy arrays); refusing to load",
            )
        found = super().find_class(module, name)
        if (module, name) == ("builtins", "range"):
            return self._bounded(found, lambda *args: len(range(*args)), f"{module}.{name}")
        if (module, name) == ("builtins", "bytearray"):
            return self._bounded(
                found, lambda *args: args[0] if args and isinstance(args[0], int) else 0, f"{module}.{name}"
            )
        if name == "_reconstruct":
            return self._bounded(found, _array_size, f"{module}.{name}")
        return found

    def _bounded(self, build, size_of, what: str):
        """``build`` that first checks the size ``size_of(*args)`` of what it would build."""

        def bounded(*args):
            size = size_of(*args)
            if size > MAX_ELEMENTS:
                raise SceneLogError(
                    self.source,
                    "pickle",
                    f"{what} asks for {size} elements (at most {MAX_ELEMENTS}); refusing to load",
                )
            return build(*args)

        return bounded

    def persistent_load(self, pid):
        raise SceneLogError(self.source, "pickle persistent id", f"{pid!r} is not allowed; refusing to load")


def _array_size(cls, shape, dtype) -> int:
    """Elements of ``numpy.core.multiarray._reconstruct(cls, shape, dtype)`` (counted by bytes beyond
    ``MAX_ARRAY_BYTES``, so a wide dtype cannot slip through)."""
    import numpy as np

    count = math.prod(int(n) for n in np.atleast_1d(shape))
    item = np.dtype(dtype).itemsize if not isinstance(dtype, bytes) else 1
    return count if count * item <= MAX_ARRAY_BYTES else max(count, MAX_ELEMENTS + 1)


def load_pickle(path: str | Path):
    """Load a pickle of plain containers and numpy arrays from ``path`` without running foreign code."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise SceneLogError(str(path), "file", f"cannot read: {error.strerror or error}") from error
    return loads(data, str(path))


def loads(data: bytes, source: str = "<bytes>"):
    try:
        return RestrictedUnpickler(io.BytesIO(data), source).load()
    except SceneLogError:
        raise
    except Exception as error:  # truncated or corrupt streams raise many different types
        raise SceneLogError(
            source, "pickle", f"not a readable pickle: {type(error).__name__}: {error}"
        ) from error
