"""Shared fixtures: the rig DBC and a small recording of synthetic rig traffic."""

import pytest

from rigval.acquisition.dbc import load_dbc, rig_dbc_path
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.acquisition.synthetic_traffic import rig_frames


@pytest.fixture(scope="session")
def rig_db():
    return load_dbc(rig_dbc_path())


@pytest.fixture(scope="session")
def rig_traffic(rig_db):
    """4 s of every rig.dbc message on two buses."""
    return rig_frames(rig_db, 4.0, bus_names=("powertrain", "dyno"))


@pytest.fixture(scope="session")
def rig_recording(tmp_path_factory, rig_traffic):
    """A closed recording of `rig_traffic` with the decoded layer, in 0.25 s blocks/chunks."""
    path = tmp_path_factory.mktemp("rec") / "rig.mcap"
    text = rig_dbc_path().read_text()
    with RecordingWriter(path) as w:
        w.add_session_metadata({"cycle": "UDDS", "operator": "tester"})
        for bus in rig_traffic.bus_names:
            w.add_bus(bus, dbcs=[("rig.dbc", text)], config={"interface": "virtual"})
        write_in_blocks(w, rig_traffic, 0.25)
    return path


def write_in_blocks(writer, frames, block_s: float, close_chunks: bool = True) -> None:
    """Write frames bus by bus in time blocks, closing chunks per block like the logger."""
    import numpy as np

    ts = frames.timestamp_ns
    edges = np.arange(int(ts[0]), int(ts[-1]) + int(block_s * 1e9), int(block_s * 1e9))
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        for index, bus in enumerate(frames.bus_names):
            rows = np.flatnonzero((ts >= lo) & (ts < hi) & (frames.bus == index))
            if rows.size:
                writer.write_bus_frames(bus, frames.take(rows))
        if close_chunks:
            writer.close_chunk()
