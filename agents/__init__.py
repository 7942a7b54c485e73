"""The per-robot agent: pure estimator and policy, and a thin Zenoh node."""
