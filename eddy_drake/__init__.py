"""eddy_drake: contact-free manipulation of conductive objects with rotating magnetic fields.

Subpackages, grouped by concern (lower layers never import higher ones):

- ``common``: argument checks, port vector layouts, rotations, atomic file output;
- ``physics``: the wrench models (Eqs. 1-16, the exact sphere, FEM responses), objects and shapes,
  the simulated world, drag (Eq. 24), source layouts;
- ``rig``: the Omnimagnet drivers' numerics and the LCM messages;
- ``control``: PD feedback, the inverse policies (Eqs. 17-18, superposition), trajectories,
  authority and source placement;
- ``estimation``: identification of the object's parameters (Eqs. 20-25);
- ``sensing``: the fiducial camera and pose tracking;
- ``scenario``: the typed scenario, its loading and checks, the shipped scenarios;
- ``systems`` and ``diagrams``: the Drake LeafSystems and the diagrams built from them;
- ``runs``: what a run writes, metrics, sweeps;
- ``cli``: the ``eddy-drake`` command.
"""
