"""``python -m ductbot_bringup.cli VERB ...`` (what ``./ductbot`` runs).

The entry module is a ``__main__`` so that the processes multiprocessing spawns (the Dask workers
of ``sweep`` and ``tune``) do not import it again: they import only what their tasks need, not
every verb, rclpy and matplotlib (docs/sweeps.md, "Where the time goes")."""

from ductbot_bringup.cli.main import main

raise SystemExit(main())
