"""Simulator of the paper's two-speed DCT electric vehicle (forward-facing, fixed step)."""
