"""The synthetic "paper track": a SUMO network that drives the AFSMC-DOB paper's profiles.

The seed paper gives its speed and curvature profiles only as figures from CarSim. ``docs/model.md`` §5.1
(with errata E1) proposes a synthetic pair, written as functions of the time ``t`` from the ego's
start. This package turns that pair into road geometry and writes it as a SUMO network:

- ``profiles``: the speed and curvature profiles in paper time and arc length, the edges' speed limits;
- ``design``: the designed lane-0 centreline and the edge list (:func:`.design.design`);
- ``build``: the plain XML, netconvert, ``network.toml`` with the friction profile ``paper-cos``
  (:func:`.build.build`; ``lateral-study networks build paper_track``);
- ``measure``: a built net checked against the design (:func:`.measure.measure_net`).

Only ``build`` (netconvert, through :mod:`sumo_bridge.sumo.netconvert`, and the reference path of the
route for the friction profile) and ``measure`` (reads the net through :mod:`sumo_bridge.sumo`) touch
SUMO; ``profiles`` and ``design`` are pure numpy.
"""
