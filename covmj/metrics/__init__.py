"""Figures a run is judged on, computed from plain arrays: border excursions, coverage curves, encounters."""
