"""Files written whole or not at all: atomic writes beside the target (the temporaries of
killed writers cleaned up), SHA-256 of a file, and figures saved the same way. No HDF5 here:
a command that writes a CSV or a YAML file does not load h5py."""
from __future__ import annotations

import hashlib
import os
import socket
import tempfile
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "file_sha256", "remove_stray_temporaries", "save_figure"]


def _temp_prefix(path: Path, pid: int) -> str:
    # The host as well as the process: a folder shared between machines (NFS, containers on one
    # volume) sees other hosts' process ids, which say nothing here.
    return f".{path.name}.{pid}@{socket.gethostname()}."


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    return True


def remove_stray_temporaries(path) -> list:
    """Remove the temporary files that writers of ``path`` killed outright
    (``kill -9``, a power cut) left beside it; return what was removed.

    A temporary's name carries its writer's process id and host
    (``.NAME.<pid>@<host>.<random>.tmp``): only this host's whose writer is gone are
    removed, so a concurrent writer's file (here or on another host) is left alone.

    Parameters
    ----------
    path : path-like
        The file whose folder is searched for its writers' temporaries.
    """
    import glob

    path = Path(path)
    removed = []
    if not path.parent.is_dir():
        return removed
    host = socket.gethostname()
    for stray in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        writer, _, rest = stray.name[len(path.name) + 2:].partition("@")
        if writer.isdigit() and rest.startswith(f"{host}.") and not _process_alive(int(writer)):
            stray.unlink(missing_ok=True)
            removed.append(stray)
    return removed


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; move it onto ``path`` only if
    the block finishes, so an interrupted write never leaves a half file.

    The file gets the mode a plain ``open`` would give it (0666 less the
    umask; a temporary file alone would be 0600), and the temporaries of
    earlier writers of ``path`` that were killed outright are removed first.

    Parameters
    ----------
    path : path-like
        The file to write; its folder is made if missing.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stray_temporaries(path)
    handle, tmp = tempfile.mkstemp(prefix=_temp_prefix(path, os.getpid()), suffix=".tmp", dir=path.parent)
    os.close(handle)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as error:
        Path(tmp).unlink(missing_ok=True)
        if error.filename is None and error.errno is not None:   # a failed write names no file: name the target
            raise OSError(error.errno, error.strerror, str(path)) from error
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes.

    Parameters
    ----------
    path : path-like
        The file to hash.
    """
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def save_figure(figure, path) -> Path:
    """Save a matplotlib Figure as PNG atomically.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
    path : path-like
        The PNG to write (110 dpi).
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, dpi=110, format="png")
    return path
