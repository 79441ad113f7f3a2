"""Measurement: sub-pixel edges, lines, corners and entity lengths from an image."""
