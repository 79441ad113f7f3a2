"""Commissioning: the camera calibrated from images of a ChArUco target (intrinsics.py)."""

# Hand-eye views by default: with 45 the calibrated cell's length error is expected at 1.05x the exact
# cell's (15: 1.5x, 30: 1.2x; benchmarks/hand_eye_error_sources.py, docs/commissioning.md section 6):
# the hand-eye's z along the optical axis, a scale error, is seen only through the tilts, and more of
# them average it. (Here, not in hand_eye_poses.py: the CLI's parser reads it without numpy.)
DEFAULT_VIEWS = 45
