"""Figures (matplotlib, Agg backend: they are written to files, never shown)."""

import matplotlib

matplotlib.use("Agg")
