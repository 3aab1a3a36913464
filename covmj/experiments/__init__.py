"""Experiments: sweeps of seeds, cases, presets and parameters (local pool or Ray), and reports.

``tasks`` expands a sweep into tasks; ``backends`` runs them; ``store`` writes each run folder
atomically; ``table`` flattens summaries into ``runs.csv``; ``sweep`` ties these together and resumes.
The report: ``archive`` reads runs.csv (a sweep folder's
or an archived copy with its curves) into settings, ``stats`` holds the intervals and tests, ``labels``
names settings, ``tables``, ``figures`` and ``ledger`` (the claims ledger) make the report's parts,
``explain`` the reproduction's generated explanations, ``report`` the command.
Presets (``presets/*.toml``) and the paper's reported numbers (``paper.toml``) are data files.
Nothing heavy is imported here: matplotlib and Ray load only when a report or a Ray sweep runs.
"""
