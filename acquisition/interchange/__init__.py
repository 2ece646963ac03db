"""Import and export of raw frames: other CAN log formats <-> rigval recordings.

`import_frames.import_file` (python-can readers: .log candump -L, .asc, .blf, .trc, .csv,
.mf4) and `export_frames.export_raw` (.blf, .asc, .log, .csv, .trc, .mf4). What each format
can hold is in `formats.FORMATS`. Decoded signals out (parquet/csv, long or resampled wide)
is `rigval.analysis.export_signals`, since it resamples.
"""
