"""Studies of many runs: specs, the worker pool, batches (local or Dask), tables.

- ``spec``: a study TOML -> a validated, ordered list of runs with stable ids; ``pool``: the one worker
  pool (spawned processes, one SUMO each), used by every caller; ``batch``: a study into a folder
  (records, ``runs.csv``, manifest, resume); ``dask_backend``: the same on a Dask cluster; ``table``:
  grouped statistics of a batch folder; ``compare``: summaries and overlay figures of any runs you have.

May import ``sumo_bridge.sim``, ``sumo_bridge.runner``, ``sumo_bridge.package_data`` and
``sumo_bridge.errors`` (and ``vehiclemodel``,
``controllers``); never ``sumo_bridge.sumo`` directly, ``paper``, ``cli`` or ``bench``.
"""
