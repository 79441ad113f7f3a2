"""Commissioning: the camera calibrated from images of a ChArUco target (intrinsics.py)."""
