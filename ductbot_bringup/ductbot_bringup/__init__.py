"""ductbot_bringup: scenario files, the offline runner, metrics and the ``ductbot`` CLI."""
