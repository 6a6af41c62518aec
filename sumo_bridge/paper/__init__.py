"""The paper reproduction, an application of the rest: ``lateral-study reproduce``.

- ``track``: the synthetic paper track (``profiles``, ``design``, ``build``: netconvert and the friction
  profile, ``measure``: the built net against the design); ``specs``: the paper's tests as data;
  ``runs``: the jobs and the reproduction run; ``report``: ``report.md`` from the tables; ``figures``: the
  figures from the saved CSVs.

May import everything in ``sumo_bridge`` except ``cli`` and ``bench``; nothing imports it but the CLI.
"""
