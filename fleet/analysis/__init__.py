"""Recordings and what is read from them: MCAP writing and reading, formation metrics,
summaries and criteria, plots, and the paper's reproduction."""
