"""The head as a rig: rest mesh, zones, muscles, bound parts, identity."""
