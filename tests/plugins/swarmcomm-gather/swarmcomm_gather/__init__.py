"""Example swarmcomm plugin: the ``gather`` task and the ``nearest`` protocol."""
