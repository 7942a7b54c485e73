"""The recorder: every sample under fleet/<run>/** into the run's MCAP, bytes as received, in a
process of its own (``python -m fleet.run.recorder``, the supervisor's identity).

- ``writer``: the subscriber and the one thread that owns the MCAP writer (Recorder);
- ``process``: the process around it: its pipes to the supervisor, the clock and commands it
  books, its status lines;
- ``link``: the supervisor's end of that process (RecorderProcess, and Recording, one part of
  a run: fleet.run.context).
"""
