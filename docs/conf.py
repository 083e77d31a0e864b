"""Sphinx configuration of the hopperpin documentation site (``make docs``)."""

from __future__ import annotations

import re
from pathlib import Path

import hopperpin

ROOT = Path(__file__).resolve().parent.parent

project = "hopperpin"
author = "The hopperpin developers"
copyright = "the hopperpin developers"
release = version = hopperpin.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
root_doc = "index"

# Every cross-reference must resolve (-n); the ones into other projects' APIs,
# whose inventories are not fetched (the build needs no network), are let be.
nitpicky = True
_EXTERNAL = (
    "np|numpy|pin|pinocchio|meshcat|matplotlib|scipy|IPython|mujoco|tomli|tornado|umsgpack|gymnasium",
    "argparse|collections|contextlib|dataclasses|enum|json|math|os|pathlib|subprocess|types|typing",
)
nitpick_ignore_regex = [(r"py:.*", rf"({'|'.join(_EXTERNAL)})(\..*)?")]
# matplotlib's classes, as the modules that draw name them for type checking only (a
# signature that names one keeps all its names unresolved, pathlib's Path among them).
nitpick_ignore = [("py:class", "Figure"), ("py:class", "Axes"), ("py:class", "Path")]
# The engine's batch, named by the environments' signatures (the engine has no API page).
nitpick_ignore += [("py:class", "CompiledBatch")]

autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False

myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3

html_theme = "alabaster"
html_title = f"hopperpin {release}"
html_static_path: list[str] = []


# The front page is the README. Its links are written for the repository: a page of
# docs/ becomes the site's page, the robot description's notes their page here, and
# any other file of the repository a download (a link to a missing file still fails).
_PAGES = {"urdf/README.md": "robot.md"}
_LINK = re.compile(r"\]\((?!https?:|mailto:|#)([^)\s]+)\)")


def _site_link(match: re.Match[str]) -> str:
    target = match.group(1)
    if target.startswith("docs/"):
        return f"]({target[len('docs/') :]})"
    return f"]({_PAGES.get(target, '../' + target)})"


def _front_page(app: object, docname: str, source: list[str]) -> None:
    if docname == "index":
        readme = (ROOT / "README.md").read_text(encoding="utf-8")
        source[0] = _LINK.sub(_site_link, readme) + "\n\n" + source[0]


def setup(app: object) -> None:
    """Put the README on the front page."""
    app.connect("source-read", _front_page)  # type: ignore[attr-defined]
