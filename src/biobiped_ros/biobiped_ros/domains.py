"""ROS domains: one per workspace for a user's commands, private ones for what runs on its own.

Every command a user starts from the workspace (``scripts/run.sh``, ``source scripts/env.sh``)
joins the workspace's domain, so that a sim in one terminal and a view, recorder or controller in
another find each other: ``scripts/env.sh`` sets ``ROS_DOMAIN_ID`` to one of :data:`WORKSPACE`,
the same for every shell of the workspace (from its path), unless ``ROS_DOMAIN_ID`` is exported
already. The study, the tests and the benches start their own nodes and take a private domain
from :data:`PRIVATE` instead (:func:`private_domain`), so that they neither hear nor disturb a
user's running nodes.
"""

from __future__ import annotations

import os
import random

WORKSPACE = range(1, 51)       # scripts/env.sh: 1 + cksum(workspace path) % 50
# Fast DDS's port formula (7400 + 250 * domain + ...) takes domains up to 232 on 16-bit ports
PRIVATE = range(51, 229)
STUDY_SPAN = 3                 # a study over ROS uses its domain and the next two (study.OverRos)
# set by a caller that hands a study its domain (the tests: one per test, tests/rosutil.py)
PRIVATE_VARIABLE = "BIOBIPED_PRIVATE_DOMAIN"


def private_domain(span: int = STUDY_SPAN, rng: random.Random | None = None) -> int:
    """``$BIOBIPED_PRIVATE_DOMAIN`` if set, else a random domain of :data:`PRIVATE` whose next
    ``span - 1`` are private too."""
    given = os.environ.get(PRIVATE_VARIABLE)
    if given:
        domain = int(given)
        if domain not in PRIVATE or domain + span - 1 not in PRIVATE:
            raise ValueError(f"{PRIVATE_VARIABLE}={given}: a private domain is {PRIVATE.start}..{PRIVATE.stop - span}")
        return domain
    return (rng or random).randint(PRIVATE.start, PRIVATE.stop - span)
