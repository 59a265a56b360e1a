"""Names a user picks among, declared where no JAX is needed to read them.

The command line checks ``--method`` and ``--device`` against these before the kernels
load. :data:`cablecap.store.DEVICES` is :data:`DEVICES`; :data:`cablecap.tensions.METHODS`
must equal :data:`TENSION_METHODS` (a test holds them together until ``tensions`` reads it
from here).
"""

from __future__ import annotations

#: Devices :func:`cablecap.store.run_grid` accepts (JAX platforms).
DEVICES = ("cpu", "gpu")

#: The tension methods of :func:`cablecap.tensions.tensions`.
TENSION_METHODS = ("min_norm", "min_sum", "closed_form", "improved_closed_form")
