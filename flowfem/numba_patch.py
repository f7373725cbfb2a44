"""The guard both numba fixes share (:mod:`flowfem.numba_inliner`, :mod:`flowfem.numba_flags`):
installed once, only if the environment does not switch it off and the installed numba still
has the code the fix stands for, with the reason in words either way."""

from __future__ import annotations

import os
from collections.abc import Callable


class GuardedPatch:
    """A fix to numba, installed by :meth:`apply`.

    Parameters
    ----------
    env : str
        The environment variable that switches it off (``ENV=0``).
    known : callable
        True when the installed numba has the code the fix replaces.
    install : callable
        Installs the fix.
    unknown : str
        Why it is left off when ``known()`` is false.
    """

    def __init__(self, env: str, known: Callable[[], bool], install: Callable[[], None], unknown):
        self.env, self._known, self._install, self._unknown = env, known, install, unknown
        self._applied, self._reason = False, "not tried"

    def apply(self) -> bool:
        """Install the fix (idempotent); returns :meth:`applied`."""
        if self._applied:
            return True
        if os.environ.get(self.env, "1") == "0":
            self._reason = f"switched off by {self.env}=0"
        elif not self._known():
            self._reason = self._unknown
        else:
            self._install()
            self._applied, self._reason = True, "applied"
        return self._applied

    def applied(self) -> bool:
        """True if the fix is installed."""
        return self._applied

    def status(self) -> str:
        """Why the fix is or is not installed, in words."""
        return self._reason

    def __repr__(self):
        return f"GuardedPatch({self.env}: {self._reason})"
