"""Benchmarks (``ductbot bench offline|graph``): scripts that print figures."""
