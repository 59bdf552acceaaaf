"""Example swarmcomm plugin: the ``rendezvous`` task and the ``nearest`` protocol."""
