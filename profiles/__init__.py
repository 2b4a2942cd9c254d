"""Scans of rock joints -> gridded surfaces -> 2D profiles -> roughness -> profile tables.

All lengths inside this package are in metres (SI); conversion from the user's
units (default mm) happens only at the file boundary.
"""
