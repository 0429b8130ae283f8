"""Replanning a campaign when a vehicle drops out (``uavmission fly --replan``).

A planning stage like the others: it reads the mission folder, builds new sorties for the cells the
dropped vehicle did not fly, writes them next to the others and extends ``plan.json``; it never
touches the network. The dispatch (``dispatch/campaign.py``) calls :func:`replan_folder` and flies
what it wrote.

- :mod:`.request`: what the dispatch says (:class:`Dropped`) and gets back (:class:`ReplanResult`);
- :mod:`.rebuild`: the planner's view of the folder (field, grid, every sortie) from ``plan.json``;
- :mod:`.cover`: the new sorties, each within battery minus reserve, kept apart from every other sortie;
- :mod:`.write`: the sortie files (the ``plan`` writers) and ``plan.json``'s ``replanned`` record.
"""

from __future__ import annotations

from .request import Dropped, NewSortie, Replanned, ReplanResult, replanned_sorties

__all__ = ["Dropped", "NewSortie", "ReplanResult", "Replanned", "replanned_sorties"]
