"""Public names of a package, imported from their modules on first use (PEP 562).

``models`` and ``ocp`` list their public names in ``__all__``, but importing either package
must stay cheap: the command line imports only the module of the command it runs, so that
bad input is refused in a fraction of a second, not after CasADi, numba and python-control
have loaded. A name is imported from its module the first time it is asked for
(``models.hill_chart``, ``from ocp import solve``) and then kept on the package.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, tuple[str, ...]]
                 ) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping of str to tuple of str
        Module name -> the public names it defines.

    Returns
    -------
    (callable, callable)
        ``__getattr__(name)``, importing ``name`` from its module and keeping it on the
        package, and ``__dir__()``.
    """
    source = {name: module for module, names in exports.items() for name in names}

    def __getattr__(name: str):
        if name not in source:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(source[name]), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(source))

    return __getattr__, __dir__
