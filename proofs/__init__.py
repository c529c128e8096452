"""One module per claim of the paper.

Each module ``proofs/<name>.py`` defines ``CLAIM_ID``, ``STATEMENT`` (the claim in words),
``METHOD``, ``SECTION`` and ``check() -> designkit.claims.ClaimResult``.  ``designkit prove``
runs them all; the tests run them too.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Iterator
from types import ModuleType

from designkit.claims import ClaimResult

__all__ = ["claim_modules", "run_all"]


def claim_modules() -> list[ModuleType]:
    """The claim modules of this package, in file-name order.

    Returns
    -------
    list of module
        Each module defines ``CLAIM_ID``, ``STATEMENT``, ``METHOD``, ``SECTION`` and ``check()``.
    """
    mods = []
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(mod, "check") and hasattr(mod, "CLAIM_ID"):
            mods.append(mod)
    return mods


def run_all(on_result: Callable[[ClaimResult], None] | None = None) -> list[ClaimResult]:
    """Run every claim check, in file-name order.

    Parameters
    ----------
    on_result : callable, optional
        Called with each :class:`~designkit.claims.ClaimResult` as soon as it is known (for
        progress display).

    Returns
    -------
    list of ClaimResult
        One result per claim module.
    """
    out = []
    for mod in claim_modules():
        res = mod.check()
        out.append(res)
        if on_result is not None:
            on_result(res)
    return out


def iter_claims() -> Iterator[tuple[str, str]]:
    """(id, statement) of every claim, without running them."""
    for mod in claim_modules():
        yield mod.CLAIM_ID, mod.STATEMENT
