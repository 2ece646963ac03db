"""Testing controllers against recordings (docs/testing.md): replay a session to the code
under test (`Replay`, the pytest fixture `rig_replay`), capture what it sends, and compare
it with a reference (`compare`, `assert_matches`, the fixture `rigval_reference`)."""

from rigval.testing.capture import Captured
from rigval.testing.channel import ReplayBus
from rigval.testing.compare import Comparison, Failure, assert_matches, compare
from rigval.testing.references import Reference
from rigval.testing.replay import Replay
from rigval.testing.signals import Signals, recording_signals

__all__ = ["Captured", "Comparison", "Failure", "Reference", "Replay", "ReplayBus", "Signals",
           "assert_matches", "compare", "recording_signals"]
