"""Diagram builders: the station (world or rig), the shared control stack, simulation, hardware, emulator, replay."""
