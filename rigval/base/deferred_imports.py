"""Importing only what is used: a module that runs its code when a name it defines is first
looked up, and python-can without asammdf until an MF4 file is read or written. The `rigval`
command installs these before anything else; so does each worker of the batch's local Dask
cluster (`dask_setup`), which would otherwise pay ~2 s of imports on its first session.
"""

import importlib
import importlib.machinery
import importlib.util
import sys
import types


class _OnFirstUse(types.ModuleType):
    """A module whose code runs when a name it defines is first looked up."""

    def __getattr__(self, name: str):
        self.__class__ = types.ModuleType
        self.__spec__.loader.exec_module(self)
        return getattr(self, name)


def _defer_until_used(package: str, name: str) -> None:
    """`package.name` (not imported yet) runs its code when a name it defines is first
    looked up, not when it is imported (`_OnFirstUse`)."""
    full = f"{package}.{name}"
    if package in sys.modules or full in sys.modules:
        return
    top = importlib.util.find_spec(package)
    spec = top and importlib.machinery.PathFinder.find_spec(full, top.submodule_search_locations)
    if spec is None:
        return
    module = importlib.util.module_from_spec(spec)
    module.__class__ = _OnFirstUse
    sys.modules[full] = module


class _Mf4WithoutAsammdf:
    """Loads python-can's MF4 module, when python-can is imported, without asammdf (with
    sympy, ~2 s); asammdf comes in when an MF4 reader or writer is first made."""

    def find_spec(self, name: str, path=None, target=None):
        if name != "can.io.mf4":
            return None
        sys.meta_path.remove(self)  # a reload later finds the module as usual
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is not None:
            spec.loader = self._Loader(spec.loader)
        return spec

    class _Loader:
        def __init__(self, loader):
            self.loader = loader

        def __getattr__(self, name: str):  # the file loader's other methods
            return getattr(self.loader, name)

        def create_module(self, spec):
            return None

        def exec_module(self, mf4) -> None:
            sys.modules["asammdf"] = None  # `import asammdf` fails: mf4 sets asammdf = None
            try:
                self.loader.exec_module(mf4)
            finally:
                del sys.modules["asammdf"]

            def with_asammdf(init):
                def init_with_asammdf(self, *args, **kwargs):
                    if mf4.asammdf is None:
                        importlib.reload(mf4)  # same module dict: these classes see asammdf
                    init(self, *args, **kwargs)
                return init_with_asammdf

            for cls in (mf4.MF4Reader, mf4.MF4Writer):
                cls.__init__ = with_asammdf(cls.__init__)


def _defer_asammdf() -> None:
    """python-can, whenever it is imported, comes without asammdf (`_Mf4WithoutAsammdf`)."""
    if "can" not in sys.modules and "asammdf" not in sys.modules:
        sys.meta_path.insert(0, _Mf4WithoutAsammdf())


def defer_unused_imports() -> None:
    """Import no module a command does not use (call it before the libraries are imported):
    cantools imports its tester, which imports python-can (~0.14 s), though a DBC is read
    without it; numba's first compiled call imports scipy.linalg (~0.1-0.4 s) only to find
    its BLAS module; python-can imports asammdf (with sympy, ~2 s) for its MF4 module."""
    _defer_until_used("cantools", "tester")
    _defer_until_used("scipy", "linalg")
    _defer_asammdf()


def dask_setup(worker=None) -> None:
    """A Dask worker preload (`preload=["rigval.base.deferred_imports"]`): the batch's
    workers import what their sessions use, as the CLI does."""
    defer_unused_imports()
