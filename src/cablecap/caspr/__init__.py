"""Read robots from CASPR's XML model files (``NAME_bodies.xml`` + ``NAME_cables.xml``).

CASPR (the MATLAB cable-robot platform) describes a robot by two files: the *bodies* file
(the kinematic tree: one ``<link_rigid>`` per link with its joint, mass, centre of mass,
inertia about the centre of mass, parent and location) and the *cables* file (one or more
``<cable_set>``\\ s of cables, each with force bounds and an ordered list of attachments,
link 0 being the base). :func:`load_caspr` turns such a pair into a :class:`~cablecap.Robot`.

What is read, and how:

- every joint type of :data:`cablecap.joints.JOINT_TYPES`, ``R_AXIS`` and ``P_AXIS``
  with their ``axis="x y z"`` attribute (in the parent's joint frame; normalized, with a
  :class:`CasprWarning` when its length is off 1 by more than 1e-3, since CASPR uses it
  as given); the quaternion joints and anything else are refused; joints with
  ``actuated="true"`` (hybrid robots) get actuators with the bounds ``+-tau_max`` given
  to :func:`load_caspr`; the files hold none, so without ``tau_max`` the actuators are
  unbounded (``tau_min = -inf``, ``tau_max = inf``), CASPR's own meaning;
- the inertia must be given about the centre of mass (``<inertia ref="com">``, CASPR's
  only kind) and becomes the symmetric matrix
  ``[[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]``, in the link frame. Planar
  models sometimes give only the moment their joints can excite (``Ixx = Iyy = 0``,
  ``Izz > 0``), which is not a physical 3-D inertia; when every rotational joint from
  the base to the link turns about one axis, only that moment enters the dynamics, and
  the link gets the thin-lamina inertia with that moment (a
  :class:`CasprInertiaWarning` says so); otherwise the file is refused;
- ``cable_ideal`` cables with their ``force_min`` / ``force_max`` and, where given, their
  ``diameter``; the stiff actuated kinds (:data:`IDEAL_LIKE`: series-spring and
  variable-stiffness cables) with their stiffness law too (CASPR's, kept as
  :attr:`~cablecap.Cable.stiffness`, :mod:`cablecap.stiffness`; no capability metric
  reads it: stiffness changes how a force is reached, not which forces are available);
  a property cablecap does not read gives one :class:`CasprWarning` per cable set;
  passive springs
  (``cable_passive_linear_spring``: ``K``, ``l0``) become the robot's
  :class:`~cablecap.model.Spring`\\ s, whose force ``K (l - l0)`` enters the dynamics
  with gravity; any other kind in the *selected* cable set is refused (other sets of the
  same file may hold them);
- duplicate cable names in a set, which CASPR accepts, are made unique as ``1``, ``1#2``,
  ``1#3``, ... in file order, with a :class:`CasprWarning` (cablecap's own TOML format
  refuses duplicates);
- a ``<base_rotating_pulley>`` as a cable's first attachment (``fixed_location``,
  ``cable_entry_vector``, ``pulley_radius``: a :class:`~cablecap.model.Pulley`), and a
  ``<screw_base_rotating_pulley>`` as such a pulley at its ``constant_winch_point``
  (``cable_pulley_entry_vector``), with a :class:`CasprWarning` that the outlet's travel
  along the screw drum's ``winch_vector`` is ignored (CASPR starts it from a hardware
  reading that the file does not hold; it moves a few mm per metre of cable);
- ``attachment_reference`` (``"com"`` or ``"joint"``) is kept on every attachment;
- ``q_min`` / ``q_max`` joint attributes become the link's limits; ``q_initial`` is read
  by :func:`initial_pose`; ``end_location``, display settings and operational spaces
  are ignored;
- gravity is CASPR's implicit ``(0, 0, -9.81)`` m/s^2.

Files are parsed with :mod:`defusedxml`: a DOCTYPE is allowed (CASPR files name a DTD)
but never fetched, and any entity declaration is refused before anything is expanded, so
a hostile file can neither read local files (external entities, XXE) nor blow up memory
(entity-expansion "billion laughs"). Every problem raises :class:`~cablecap.LoadError`
naming the file, the line and the element.
"""

from __future__ import annotations

from ._load import cable_set_ids, initial_pose, load_caspr
from ._vocabulary import CASPR_GRAVITY, IDEAL_LIKE, CasprInertiaWarning, CasprWarning

__all__ = [
    "CASPR_GRAVITY",
    "IDEAL_LIKE",
    "CasprInertiaWarning",
    "CasprWarning",
    "cable_set_ids",
    "initial_pose",
    "load_caspr",
]
