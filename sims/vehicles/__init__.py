"""Shipped vehicle parameter files (TOML)."""
