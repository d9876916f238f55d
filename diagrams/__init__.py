"""Diagram builders (simulation, hardware, the shared control stack), scenarios and the CLI."""
