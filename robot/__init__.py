"""Digit: locomotion envelope, reduced-order planning, low-level control, MuJoCo simulation."""
