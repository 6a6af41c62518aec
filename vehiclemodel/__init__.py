"""Vehicle plant, tyres, reference path and integrators: pure numerics, never SUMO."""
