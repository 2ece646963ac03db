"""Acquisition: the rig CAN database, loggers and the MCAP recording format."""
