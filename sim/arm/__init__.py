"""Planar n-link arm plants with a drifting tool (eqs. 12-14), presets and a 1 kHz RK4 integrator."""
