"""Test-suite set-up: hypothesis profiles.

With the environment variable ``CI`` set (``.ci/run`` runs with ``CI=true``) hypothesis is
derandomized: every run draws the same examples, so CI cannot fail on an example no other
run will see again (a failing example is still printed with its reproduction blob). Other
runs (``dev``) draw new examples each time, as hypothesis does by default. Neither profile
has a deadline: the first example of a test compiles JAX kernels, seconds at a time.

A test's own ``@settings(...)`` overrides only what it names and inherits the rest from
the profile loaded here (conftest.py is imported before the test modules).
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    print_blob=True,
    # Derandomized runs replay no saved examples either: the same examples on any machine.
    database=None,
)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")
