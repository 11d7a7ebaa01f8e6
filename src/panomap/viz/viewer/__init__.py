"""The browser viewer: a three.js page served from memory by a small Python HTTP server.

``panomap.run.view.run_scene(RUN)`` reads a run folder into a :class:`ViewScene`;
:class:`ViewerServer` serves it (and takes a new one while mapping runs, see
:mod:`panomap.viz.viewer.live`); ``export_html`` writes it as one offline HTML file.
docs/viewer.md says why three.js and not viser or rerun.
"""

from panomap.viz.viewer.scene import ViewScene

__all__ = ["ViewScene"]
