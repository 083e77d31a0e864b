"""The documentation site's sources: the front page's order and the notebooks it shows.

The build itself (``make docs``, Sphinx with -n -W) runs in CI after the tests.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def _conf():
    spec = importlib.util.spec_from_file_location("docs_conf", DOCS / "conf.py")
    assert spec is not None and spec.loader is not None
    conf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(conf)
    return conf


def test_front_page_is_the_readme_with_the_replay_after_its_first_paragraph() -> None:
    conf = _conf()
    source = [(DOCS / "index.md").read_text(encoding="utf-8")]
    conf._front_page(None, "index", source)
    page = source[0]
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    title, quick_start = readme.index("# hopperpin"), readme.index("\n## Quick start")
    replay = page.index('<iframe src="replay.html"')
    assert page.index("# hopperpin") == title == 0
    assert page.index(readme[title:quick_start].strip()) < replay < page.index("## Quick start")
    assert page.index("## References") < page.index("{toctree}")  # the whole README, then
    assert "](docs/" not in page  # links made the site's


def test_every_notebook_has_a_page() -> None:
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    listed = re.findall(r"^notebooks/(\S+)$", index, flags=re.MULTILINE)
    assert listed == sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))


def test_notebooks_are_executed_with_a_cache_outside_the_build_folder() -> None:
    conf = _conf()
    assert conf.nb_execution_mode == "cache" and conf.nb_execution_raise_on_error
    assert "_build" not in Path(conf.nb_execution_cache_path).relative_to(DOCS).parts
