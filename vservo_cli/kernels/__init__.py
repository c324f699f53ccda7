"""Which kernels run: the compiled ones (``vservo_cli.kernels._native``, built by ``pip install .``) or
their pure-Python twins, which stay the reference and the fallback.

``native`` is the compiled module, or None when it was not built (no C compiler at install time)
or when the environment variable ``VSERVO_PURE_PYTHON`` is set to anything but ``0`` or empty,
which the test suite uses to run both paths.
"""

import os
from types import ModuleType


def _load() -> ModuleType | None:
    if os.environ.get("VSERVO_PURE_PYTHON", "") not in ("", "0"):
        return None
    try:
        from vservo_cli.kernels import _native as _kernels
    except ImportError:
        return None
    return _kernels


native = _load()
