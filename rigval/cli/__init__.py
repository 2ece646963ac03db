"""The `rigval` command line: one module per subcommand, found by name in this package."""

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


# cantools imports its tester, which imports python-can (~0.14 s); a DBC is read without it
_defer_until_used("cantools", "tester")
# numba's first compiled call imports scipy.linalg (~0.1-0.4 s) only to find its BLAS module
_defer_until_used("scipy", "linalg")
_defer_asammdf()


def add_signal_map_option(parser) -> None:
    """`--signal-map FILE.toml`, shared by the subcommands that decode or attach signals."""
    parser.add_argument("--signal-map", metavar="FILE.toml",
                        help="map canonical signals to this DBC's signals (with unit and sign "
                        "conversion); at analysis it wins over the recording's attached map")


def add_storage_options(parser) -> None:
    """`--storage-option KEY=VALUE` and `--cache DIR`, for the subcommands that read (or
    write) URLs: s3://, gs://, az://, http(s):// (docs/remote.md)."""
    parser.add_argument("--storage-option", action="append", metavar="KEY=VALUE",
                        help="fsspec storage option for URLs (repeatable; e.g. "
                        "endpoint_url=http://127.0.0.1:9000, anon=true, "
                        "client_kwargs.region_name=eu-west-1); credentials are better left "
                        "to the environment (AWS_*, FSSPEC_S3_*). Never written to outputs")
    parser.add_argument("--cache", metavar="DIR",
                        help="keep the blocks read from URLs in DIR (fsspec block cache), so "
                        "a second read of them is local")


def apply_storage_options(args) -> None:
    """Make the parsed storage options the ones every URL is opened with."""
    from rigval.base.storage import configure, parse_storage_options

    configure(parse_storage_options(args.storage_option), args.cache)
