"""Testing controllers against recordings (docs/testing.md): replay a session to the code
under test (`Replay`, the pytest fixture `rig_replay`), capture what it sends, and compare
it with a reference (`compare`, `assert_matches`, the fixture `rigval_reference`).

The names load on first use, so the pytest plugin costs nothing at start-up in a project
whose tests do not use it."""

import importlib

_HOMES = {"Captured": "capture", "Comparison": "comparison", "Failure": "comparison",
          "assert_matches": "comparison", "compare": "comparison", "Reference": "references",
          "ReplayBus": "channel", "Replay": "replay", "Signals": "signals",
          "recording_signals": "signals"}
__all__ = sorted(_HOMES)


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_HOMES[name]}"), name)
