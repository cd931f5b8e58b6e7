"""Core data types, camera geometry, configuration, errors and the plug-in registry.

This layer depends on NumPy and OpenCV only; every other layer may import it.
"""
