"""Figures: matplotlib maps and bull's-eye plots (needs the ``render`` extra)."""
