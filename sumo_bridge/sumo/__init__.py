"""The SUMO side: the only code that imports libsumo, traci or sumolib or runs netconvert.

- ``session``: start and always stop SUMO (libsumo, or TraCI over a socket); ``ego``: ``moveToXY`` at the
  front bumper and the angle conventions; ``backend``: ``SumoBackend`` (the loop's ``TrafficBackend``),
  traffic insertion and refill, and SUMO alone for the bench;
- ``network``: the catalogue, reading a net, lane friction; ``geometry``: a route's lane sequence, joined
  lane-centre polyline and reference path; ``pathcache``: reference paths cached by content; ``road``:
  Scenario -> Road (route by name, edge list or auto); ``autoroute``: ``--route auto``; ``osm`` and ``netconvert``: the
  OpenStreetMap import and the wheel's netconvert.

May import ``sumo_bridge.sim`` (its types: Road, RunSetup, TrafficContext), ``sumo_bridge.errors``,
``vehiclemodel`` and ``controllers``; never ``studies``, ``paper``, ``runner``, ``cli`` or ``bench``.
"""
