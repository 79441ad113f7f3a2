"""Pure leaf package shared by every layer (numpy/scipy only, imports nothing of viper):
configuration errors, rotations and rigid transforms, units, lens tables, robot DH data."""
