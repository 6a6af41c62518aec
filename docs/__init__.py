"""The documentation (``docs/*.md``), shipped in the wheel as the package ``sumo_bridge.docs`` so that an
installed package has the files its messages cite (``lateral-study controllers`` cites ``docs/model.md``).
Not code: see ``sumo_bridge/package_data.py``."""
