"""The one way this project imports OMPL (PyPI `ompl==1.7.0`, whose py++ bindings let Python subclass the control
samplers the thesis strategies need).

Its `ompl/util/__init__.py` calls `ompl.dll_loader`, which loads a second copy of libompl (site-packages'
`libompl.so`) beside the one the extension modules link (`ompl.libs/libompl-*.so.1.7.0`); a global is then
destroyed twice at interpreter exit and the process dies with SIGSEGV or abort after Python has finished
(`shared/reference/ompl-control-python-facts.md`). Replacing the loader with a no-op before the first submodule
import leaves only the bundled copy: everything imports, plans, and exits 0. `tests/conftest.py` applies the same
patch before pytest collects anything, so a crash at exit can never turn a red run green or a green run red."""

from __future__ import annotations

import ompl


def _bundled_libompl_only(lib: str, path: str) -> None:
    """The extension modules load their bundled libompl themselves: loading another copy is what crashes."""


ompl.dll_loader = _bundled_libompl_only

from ompl import base as ob  # noqa: E402
from ompl import control as oc  # noqa: E402
from ompl import util as ou  # noqa: E402

ou.setLogLevel(ou.LOG_WARN)

__all__ = ["ob", "oc", "ou"]
