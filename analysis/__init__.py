"""Analysis: decoding recordings, rig SOC and range, alignment and correlation metrics."""
