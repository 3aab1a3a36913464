"""``covmj falsify``: search a scenario's perturbations for the run that breaks its team (docs/falsify.md).

``space`` maps points of the unit cube to runs (obstacle schedule, noise, seed); ``search`` runs candidates on
the sweep backends, cached and resumable, with CMA-ES or at random; ``report`` writes what was found so that
``covmj run`` replays it; ``emit`` turns it into a pytest file; ``command`` holds the folder and sequences them.
"""
