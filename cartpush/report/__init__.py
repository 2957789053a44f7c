"""Figures and files the commands write: PNGs, and metrics.json written atomically."""
