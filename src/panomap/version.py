"""The package version, in a module of its own: a module that records it (run.json) imports
this leaf instead of the root package, whose lazy ``panomap.Run`` would close a cycle."""

__version__ = "0.1.0"
