"""Pure maths of the paper: visual measurements and control laws (no I/O)."""
