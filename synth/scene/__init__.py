"""Procedural scene content: meshes (``mesh``), static objects (``objects``), divers (``diver``)
and whole worlds (``world``)."""
