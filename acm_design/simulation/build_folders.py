"""The cache folder of compiled libraries and the build folders inside it.

Cache folder (:func:`cache_dir`)
    ``$ACM_DESIGN_CACHE``, else ``$XDG_CACHE_HOME/acm-design``, else
    ``~/.cache/acm-design``.  An unusable one is replaced by a per-user folder in
    the temporary folder (:func:`fallback_dir`, checked by :func:`check_private`).

Build folders
    Each build compiles in its own folder ``.build-<pid>-<host>-<random>``
    (:func:`make_build_dir`; ``<host>``: a hash of the host name).  A build
    killed mid-way leaves its folder behind; the next build removes such
    folders once their process is gone (same host) or they are older than an
    hour (:data:`STALE_SECONDS`; :func:`sweep`).
"""

from __future__ import annotations

import errno
import hashlib
import os
import shutil
import socket
import stat
import tempfile
import time
from pathlib import Path

STALE_SECONDS = 3600.0
"""Age after which a leftover build folder is removed whatever its process."""

BUILD_PREFIX = ".build-"
HOST = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]


def cache_dir() -> Path:
    """Folder of the compiled-library cache.

    Returns
    -------
    Path
        ``$ACM_DESIGN_CACHE``, else ``$XDG_CACHE_HOME/acm-design``, else
        ``~/.cache/acm-design`` (it need not exist or be usable: see the module doc).
    """
    if os.environ.get("ACM_DESIGN_CACHE"):
        return Path(os.environ["ACM_DESIGN_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "acm-design"


def fallback_dir() -> Path:
    """Per-user cache folder in the temporary folder."""
    try:
        base = tempfile.gettempdir()
    except OSError:
        base = os.sep + "tmp"
    user = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    return Path(base) / f"acm-design-cache-{user}"


def check_private(folder: Path) -> None:
    """Create ``folder`` (mode 700); OSError unless it is this user's and nobody else's."""
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    st = os.lstat(folder)
    if not stat.S_ISDIR(st.st_mode):
        raise NotADirectoryError(f"{folder} is not a folder")
    if hasattr(os, "getuid") and (st.st_uid != os.getuid() or st.st_mode & 0o022):
        raise PermissionError(errno.EACCES, "not a folder of this user only")


def make_build_dir(folder: Path) -> Path:
    """A fresh build folder in ``folder`` (created), after removing stale ones."""
    folder.mkdir(parents=True, exist_ok=True)
    sweep(folder)
    return Path(tempfile.mkdtemp(prefix=f"{BUILD_PREFIX}{os.getpid()}-{HOST}-", dir=folder))


def sweep(folder: Path) -> None:
    """Remove build folders left by killed builds (best effort)."""
    now = time.time()
    try:
        entries = [e for e in os.scandir(folder) if e.name.startswith(BUILD_PREFIX)]
    except OSError:
        return
    for entry in entries:
        try:
            if not is_stale(entry.name, entry.stat(follow_symlinks=False).st_mtime, now):
                continue
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path, ignore_errors=True)
            else:
                os.unlink(entry.path)
        except OSError:
            pass


def is_stale(name: str, mtime: float, now: float) -> bool:
    if now - mtime > STALE_SECONDS:
        return True
    parts = name[len(BUILD_PREFIX) :].split("-")
    if len(parts) >= 2 and parts[0].isdigit() and parts[1] == HOST:
        return not _alive(int(parts[0]))
    return False  # another host's (or an unknown) build: only its age tells


def _alive(pid: int) -> bool:
    if pid == os.getpid() or os.name != "posix":  # os.kill(pid, 0) would kill on Windows
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. another user's process
        return True
    return True
