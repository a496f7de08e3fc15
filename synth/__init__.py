"""SeaScope's synthetic data engine: physics-based underwater scenes with exact ground truth.

Modules: ``scene`` (trimesh meshes: seabed, rocks, reefs, plants, wrecks, robots, fish, divers),
``render`` (embree ray casting), ``water`` (Akkaynak-Treibitz image formation, Jerlov water types),
``camera`` (intrinsics, poses, stereo, multi-robot views), ``samples`` (the :class:`Sample` record
and generators), ``datasets`` (iterable datasets, low-resolution versions), ``writers`` (EUVP /
UFO-120 / USR-248 / SUIM layouts + manifest), ``realism`` (statistics against real images),
``sample_media`` (the project's demo footage). ``app`` never imports this package at import time.
"""
