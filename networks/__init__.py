"""The shipped data: the network catalogue (``<name>/network.toml``), study specs (``studies/``) and
example scenarios (``scenarios/``). Not code: the wheel installs this folder as the package
``sumo_bridge.networks`` so that ``importlib.resources`` finds it (see ``sumo_bridge/package_data.py``)."""
