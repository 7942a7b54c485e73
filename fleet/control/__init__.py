"""The paper's maths, pure (no I/O, no middleware): control laws, visual measurements,
unicycle kinematics, planar geometry and sensing graphs."""
