"""Drake LeafSystems: thin adapters over the `eddy_drake` core, one system per module."""
