"""Import and export: other CAN log formats <-> rigval recordings, decoded signals out.

`import_frames.import_file` (python-can readers: .log candump -L, .asc, .blf, .trc, .csv,
.mf4), `export_frames.export_raw` (.blf, .asc, .log, .csv, .trc, .mf4), and
`export_signals.export_signals` (parquet/csv, long or resampled wide). What each format can
hold is in `formats.FORMATS`.
"""
