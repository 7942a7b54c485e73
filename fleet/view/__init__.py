"""Viewer channels for Foxglove (docs/design.md, "Viewer channels" and "Live"): /tf, /scene, /log
derived from the recorded samples, written into the MCAP and served live from one code path."""
