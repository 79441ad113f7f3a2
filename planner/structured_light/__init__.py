"""Structured-light (laser line + m cameras) sensor setup on the part's Gaussian map.

Seed 003 (Qian & Harding 2003, "Computational approach for optimal sensor
setup"): the signal dynamic range a laser-line sensor receives from a part with
shiny and rough spots is driven by the camera view angles, so the setup is
chosen on the Gaussian map of the inspected surfaces:

- :mod:`.gaussian_map`     area-weighted Gaussian map with diffuse coefficients
- :mod:`.spherical_hull`   hemispherical test and spherical convex hull
                           (Algorithms 1-2) plus an independent LP/gnomonic hull
- :mod:`.enclosing_circle` minimal enclosing circle (cap) on the sphere
- :mod:`.envelope`         exact upper envelope of sinusoids (Algorithm 3)
- :mod:`.rig`              sensor rig geometry (laser, cameras, angles)
- :mod:`.twist`            min-max camera view angle over the twist
                           (eqs. 3-7, Algorithm 4)
- :mod:`.intensity`        intensity and dynamic range (eqs. 1-2), optical metrics
- :mod:`.refine`           slide X / slide Y / rotation descent with perturbation
                           (sec. 4.4) and the constrained grid search
- :mod:`.setups`           the four setups of Table 1
- :mod:`.config`           the recipe's ``structured_light:`` section

Pure numpy/scipy; trimesh is used only in :mod:`.config` to load meshes.
"""
