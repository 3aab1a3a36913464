"""Experiments: sweeps of seeds, cases, presets and parameters (local pool or Ray), and reports.

``tasks`` expands a sweep into tasks; ``backends`` runs them; ``store`` writes each run folder
atomically; ``table`` flattens summaries into ``runs.csv``; ``sweep`` ties these together and resumes;
``runs`` reads a sweep folder back into settings; ``stats`` holds the t-intervals, ``figures`` and
``tables`` the report's parts, ``report`` the command.
Presets (``presets/*.toml``) and the paper's reported numbers (``paper.toml``) are data files.
Nothing heavy is imported here: matplotlib and Ray load only when a report or a Ray sweep runs.
"""
