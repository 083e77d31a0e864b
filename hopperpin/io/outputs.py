"""A run's output folder, whose files are replaced as a set.

``hopperpin simulate`` writes a run's outputs (results, summary, figures,
replay) into a fresh staging folder inside the target folder, then
*publishes* them: the previous run's outputs are removed from the target and
the new files moved in, with Ctrl-C held off for those few renames. So the
target never holds one run's figures beside another run's results, whether
the new run writes fewer files (``--no-figures``) or its writing was
interrupted (what was complete is published, and nothing of the old run
stays). Files of other names in the target are left alone.

A run's name becomes a folder name only through :func:`safe_name`, so that a
configuration's ``name = "../../x"`` cannot write outside the output folder.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

from hopperpin.files import check_regular, sigint_deferred

#: The outputs of a run, by name or pattern (the figures as ``fig06_trajectories.png`` ...).
OUTPUT_PATTERNS: tuple[str, ...] = (
    "results.npz",
    "results.csv",
    "summary.json",
    "animation.html",
    "fig[0-9][0-9]_*.png",
    "fig[0-9][0-9]_*.svg",
    "fig[0-9][0-9]_*.pdf",
)

_STAGING_PREFIX = ".hopperpin-partial-"


def safe_name(name: str, default: str = "run") -> str:
    """``name`` made safe as one file or folder name.

    Every run of characters other than ASCII letters, digits, ``_``, ``-`` and
    ``.`` becomes ``_``; leading and trailing dots and underscores go (so no
    ``..``, no hidden name); at most 100 characters. ``"../../x"`` gives ``"x"``,
    ``"soft ground"`` gives ``"soft_ground"``; an empty result gives ``default``.
    """
    out = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._")[:100].strip("._")
    return out or default


def check_writable(target: Path) -> None:
    """Fail now, before a long run, if ``target`` cannot become an output folder.

    Raises:
        NotADirectoryError: ``target``, or the nearest of its parents that
            exists, is not a folder.
        PermissionError: That folder cannot be written in.
    """
    existing = target
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise NotADirectoryError(20, "exists and is not a folder", str(existing))
    if not os.access(existing, os.W_OK | os.X_OK):
        raise PermissionError(13, "cannot write in this folder", str(existing))


def check_replaceable(target: Path) -> None:
    """Fail now, before a long run, if something a run would replace in ``target`` is not a
    regular file (a folder, a FIFO, a device or a socket named ``results.npz``, say).

    Raises:
        IsADirectoryError, NotRegularFileError: Naming that path.
    """
    if not target.is_dir():
        return
    for pattern in OUTPUT_PATTERNS:
        for path in sorted(target.glob(pattern)):
            check_regular(path)


def previous_outputs(target: Path) -> list[Path]:
    """The files in ``target`` that a run writes (see ``OUTPUT_PATTERNS``)."""
    found: dict[Path, None] = {}
    for pattern in OUTPUT_PATTERNS:
        for path in sorted(target.glob(pattern)):
            if path.is_file() or path.is_symlink():
                found[path] = None
    return list(found)


class OutputFolder:
    """A staging folder for one run's outputs inside ``target``, published as a set.

    Args:
        target: The output folder (created, with its parents, if needed).

    Attributes:
        target: The output folder.
        staging: Where the outputs are written until :meth:`publish`.
    """

    def __init__(self, target: Path) -> None:
        self.target = Path(target)
        self.target.mkdir(parents=True, exist_ok=True)
        self.staging = Path(
            tempfile.mkdtemp(dir=self.target, prefix=f"{_STAGING_PREFIX}{os.getpid()}-")
        )

    def complete_files(self) -> list[Path]:
        """The files written so far (complete: an atomic write leaves no partial file)."""
        return sorted(p for p in self.staging.iterdir() if not p.name.startswith("."))

    def publish(self) -> list[Path]:
        """Replace the previous run's outputs in ``target`` by the staged files.

        Ctrl-C is held off until the renames are done (then raised). Staging
        folders left by runs that no longer exist are removed too.

        Returns:
            The published files, in ``target``.
        """
        with sigint_deferred():
            new = self.complete_files()
            names = {p.name for p in new}
            for old in previous_outputs(self.target):
                if old.name not in names:
                    old.unlink(missing_ok=True)
            published = []
            for path in new:
                dest = self.target / path.name
                os.replace(path, dest)
                published.append(dest)
            shutil.rmtree(self.staging, ignore_errors=True)
            _remove_stale_staging(self.target)
        return published

    def discard(self) -> None:
        """Remove the staging folder and what it holds; ``target`` is left as it was."""
        shutil.rmtree(self.staging, ignore_errors=True)


def _remove_stale_staging(target: Path) -> None:
    """Remove staging folders of processes that have ended (killed before publishing)."""
    for folder in target.glob(f"{_STAGING_PREFIX}*"):
        pid = folder.name[len(_STAGING_PREFIX) :].partition("-")[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, owned by someone else
        return True
    return True
