"""raw_size: bytes per frame on disk of the raw layer (goal <= 16; BLF takes ~15.4).

Saturated synthetic rig traffic (4 buses x ~8,600 frames/s x 60 s) written like the logger
does (0.1 s blocks, chunks closed every 0.5 s, zstd); BLF of the same frames side by side.
"""

import os
import tempfile
from pathlib import Path

import can
from _rig_recording import rig_traffic, write_like_logger

from rigval.acquisition.can_messages import messages_from_frames

GOAL_BYTES_PER_FRAME = 16.0


def run() -> dict:
    frames = rig_traffic(60.0)
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(tmp) / "raw.mcap"
        write_like_logger(raw, frames, decode=False)
        full = Path(tmp) / "full.mcap"
        write_like_logger(full, frames, decode=True)
        blf = Path(tmp) / "same.blf"
        with can.BLFWriter(str(blf)) as writer:
            for msg in messages_from_frames(frames):
                writer.on_message_received(msg)
        n = len(frames)
        bpf = os.path.getsize(raw) / n
        return {
            "frames": n,
            "bytes_per_frame": round(bpf, 2),
            "blf_bytes_per_frame": round(os.path.getsize(blf) / n, 2),
            "with_decoded_layer_bytes_per_frame": round(os.path.getsize(full) / n, 2),
            "goal": f"<= {GOAL_BYTES_PER_FRAME} bytes/frame (raw layer, whole file)",
            "meets_goal": bpf <= GOAL_BYTES_PER_FRAME,
        }
