"""Exact rigid-impact hybrid solver of the VCRW equations (Asano et al., IROS 2022).

Independent of MuJoCo: it is what the MuJoCo engine is checked against.
"""
