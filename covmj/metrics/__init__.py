"""Figures of a run computed from its recorded arrays and events: pure functions, no simulation, no files.

``curves``: the coverage cost over time read as a curve (H / bound at fixed times, the area under it, when it
settles, per-run summaries, curves resampled for archiving, envelopes over seeds). ``encounters``: collision
onsets of one pair merged into encounters within a time window.
"""
