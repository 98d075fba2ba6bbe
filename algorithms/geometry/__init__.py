"""Geometric helpers: transforms, oriented boxes, hulls, direction hemispheres."""
