"""RawFrames <-> python-can Messages as python-can's file readers and writers expect them:
`channel` the bus index (an int, as BLF/ASC/MF4 store channel numbers), and one bus per
channel when reading (FD `dlc` = data length: `rigval.acquisition.can_messages`)."""

import contextlib
import logging
import warnings

import can
import numpy as np

from rigval.acquisition.can_messages import frames_from_messages, messages_from_frames
from rigval.acquisition.raw_frames import FLAG_FD, FLAG_REMOTE, RawFrames


def to_messages(frames: RawFrames, message_type: type[can.Message] = can.Message
                ) -> list[can.Message]:
    """Messages (of `message_type`) of `frames`, channel = bus index, FD dlc = data length."""
    return messages_from_frames(frames, message_type, frames.bus.tolist())


def channel_name(channel) -> str:
    """Bus name for a python-can channel: can<N> for numbers, else the cleaned text."""
    if channel is None or channel == "":
        return "can0"
    if isinstance(channel, int) or str(channel).isdigit():
        return f"can{int(channel)}"
    clean = "".join(c if c.isalnum() or c in "_-" else "_" for c in str(channel)).strip("_")
    return clean[:64] or "can0"


def from_messages(messages: list[can.Message], bus: str | None = None) -> RawFrames:
    """Time-sorted RawFrames of Messages read from a file; one bus per channel, or all on
    `bus`."""
    names = [bus or channel_name(m.channel) for m in messages]
    if not messages:
        return frames_from_messages([], bus or "can0")
    parts = [frames_from_messages([m for m, n in zip(messages, names, strict=True) if n == name],
                                  name) for name in dict.fromkeys(names)]
    frames = RawFrames.concat(parts)
    fd = (frames.flags & FLAG_FD) != 0
    # CAN FD has no remote frames (ISO 11898-1); python-can's ASC reader flags an empty FD
    # frame as remote
    frames.flags = np.where(fd, frames.flags & ~np.uint8(FLAG_REMOTE), frames.flags
                            ).astype(np.uint8)
    return frames.take(np.argsort(frames.timestamp_ns, kind="stable"))


@contextlib.contextmanager
def quiet_python_can():
    """Silence python-can's per-frame warnings (e.g. TRC's "not implemented") meanwhile."""
    log = logging.getLogger("can")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        log.setLevel(level)
