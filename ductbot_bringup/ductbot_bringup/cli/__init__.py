"""The ``ductbot`` command line: ``python -m ductbot_bringup.cli VERB ...``, one module per verb."""
