"""The scenario: its typed schema, its YAML loading and checks, the core objects built from it.

Modules, lower first (each imports only those before it):

- ``tagged_yaml``: Drake's typed YAML with every variant tagged (the writer ``dump_tagged``);
- ``schema``: the dataclasses, one per block, with their range checks (``Scenario``,
  ``ScenarioError``);
- ``build``: the core objects a scenario describes (source layout, object, trajectory, gains);
- ``checks``: every range (``validate``), the YAML text itself, and physical sense;
- ``loading``: shipped names and files, ``--scenario-text`` overrides merged by type tag,
  ``load_scenario`` and ``dump_scenario``.

The shipped scenarios are ``scenarios/*.yaml``.
"""
