"""Pure leaf package shared by every layer (numpy/scipy only, imports nothing of viper):
errors.py (ConfigError), transforms.py (rotations and rigid transforms on scipy's Rotation),
lens_table.py (focus and aperture calibration tables); later units and robot DH data."""
