"""Visualisation: rerun recordings and matplotlib figures of what the twin makes."""
