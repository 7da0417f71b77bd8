"""The project's own Digit-like MJCF (digit.xml) and its generator (build.py)."""
