"""Conformance check of a motor-driver node: ``ductbot check-driver`` (docs/interfaces.md)."""
