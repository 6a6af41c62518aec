"""The only package that talks to SUMO: sessions, networks, the co-simulation loop and the CLI."""
