"""Figures and animations of paths and closed-loop runs."""
