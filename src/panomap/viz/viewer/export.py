"""One self-contained HTML file of a scene: the same page with its scripts, style and data inline.

It opens from disk with no server and no network (the arrays are base64 in a JSON script
element that the page reads instead of fetching), so a map can be mailed to someone.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

from panomap.io.atomic import atomic_write_text
from panomap.viz.viewer.scene import ViewScene
from panomap.viz.viewer.server import static_bytes


def _inline_js(name: str) -> str:
    # "</script" cannot occur in the scripts' code, only in strings, where "<\/" means the same.
    return "<script>\n" + static_bytes(name).decode().replace("</script", "<\\/script") + \
        "\n</script>"


def export_html(scene: ViewScene, out: Path) -> Path:
    """Write the offline page to ``out`` atomically; returns the path."""
    doc = scene.manifest()
    doc["live"] = False
    doc["arrays"] = {n: {"dtype": doc["arrays"][n]["dtype"],
                         "b64": base64.b64encode(a.tobytes()).decode()}
                     for n, a in scene.arrays.items()}
    data = json.dumps(doc, allow_nan=False).replace("</", "<\\/")
    page = static_bytes("index.html").decode()
    replacements = {
        '<link rel="stylesheet" href="static/style.css">':
            "<style>\n" + static_bytes("style.css").decode() + "</style>",
        '<script src="static/three.bundle.js"></script>':
            f'<script type="application/json" id="panomap-scene">{data}</script>\n'
            + _inline_js("three.bundle.js"),
        '<script src="static/app.js"></script>': _inline_js("app.js"),
    }
    for old, new in replacements.items():
        assert old in page, f"index.html lost {old}"  # the page and this file change together
        page = page.replace(old, new)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, page)
    return out
