"""Plots and animations (never imported by algorithm code)."""
