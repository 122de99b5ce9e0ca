"""Atomic file output: no file is ever half written.

Every file the package writes (figures, reports) goes through :func:`write_bytes`: the
data is written to a temporary file in the target's own folder, flushed to disk, and
renamed over the target with :func:`os.replace` (atomic on POSIX and Windows), as
databases and editors do.  A symbolic link keeps pointing to the new file; a target that
is no regular file (a device such as ``/dev/full``, a pipe) is written in place.  A
failure at any point (a full disk, a quota, a read-only folder) leaves the old file byte
for byte as it was and removes the temporary file; the error is an ``OSError`` naming
the target.

This module imports nothing from the package, so every layer may use it.
"""
from __future__ import annotations

import io
import os
import stat
import tempfile

__all__ = ["write_bytes", "write_text", "save_figure", "FIGURE_FORMATS", "check_figure_path"]

#: the figure formats accepted (matplotlib's Agg, SVG and PDF writers)
FIGURE_FORMATS = ("png", "svg", "pdf")


def _mode_for(path):
    """Permissions of the new file: the old file's, else ``0o666`` less the umask."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def write_bytes(path, data) -> None:
    """Write ``data`` to ``path`` atomically (see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The target file; its folder must exist.
    data : bytes-like

    Raises
    ------
    OSError
        With ``filename`` the target, when the temporary file cannot be created,
        written, flushed or renamed; the target is then unchanged.
    """
    path = os.fspath(path)
    # a symbolic link: the file it names is replaced (the link stays)
    real = os.path.realpath(path) if os.path.islink(path) else path
    try:
        st = os.stat(real)
    except OSError:
        st = None
    if st is not None and not stat.S_ISREG(st.st_mode):
        # a device, a pipe (/dev/full, /dev/stdout): nothing to replace, written in place
        try:
            with open(real, "wb") as fh:
                fh.write(data)
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, path) from None
        return
    folder = os.path.dirname(os.path.abspath(real))
    base = os.path.basename(real)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, path) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _mode_for(real))
        os.replace(tmp, real)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError) and exc.filename != path:
            raise OSError(exc.errno, exc.strerror, path) from None
        raise


def write_text(path, text, encoding="utf-8") -> None:
    """:func:`write_bytes` of ``text`` encoded with ``encoding``.

    Parameters
    ----------
    path : str or os.PathLike
        The target file.
    text : str
    encoding : str, default "utf-8"

    Raises
    ------
    OSError
        As :func:`write_bytes` (the target is then unchanged).
    """
    write_bytes(path, text.encode(encoding))


def check_figure_path(path, flag="--plot"):
    """``ValueError`` unless ``path`` names a figure file that can be written: not empty,
    one of :data:`FIGURE_FORMATS` (by its extension; none means PNG), in an existing
    folder.  Checked before any computation, so that a typo costs nothing.

    Parameters
    ----------
    path : str or os.PathLike or None
        The file name given.
    flag : str
        The option, for the message.

    Returns
    -------
    str
        The format (``"png"``, ``"svg"`` or ``"pdf"``).

    Raises
    ------
    ValueError
        For an empty name, an unknown format, a missing folder or a directory.

    Examples
    --------
    >>> check_figure_path("plot.svg")
    'svg'
    """
    text = os.fspath(path) if path is not None else ""
    if not str(text).strip():
        raise ValueError(f"{flag}: the file name is empty (give a FILE.png, .svg or .pdf)")
    ext = os.path.splitext(text)[1].lstrip(".").lower()
    fmt = ext or "png"
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"{flag} {text}: unknown figure format {ext!r}; the formats are "
                         f"{', '.join(FIGURE_FORMATS)} (from the extension)")
    folder = os.path.dirname(os.path.abspath(text))
    if not os.path.isdir(folder):
        raise ValueError(f"{flag} {text}: no such folder {folder}")
    if os.path.isdir(text):
        raise ValueError(f"{flag} {text}: is a directory (a file is needed)")
    return fmt


def save_figure(fig, path, dpi=120, tight=True) -> None:
    """Render ``fig`` in memory in the format of ``path``'s extension (PNG without one)
    and write it with :func:`write_bytes`.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or os.PathLike
        The target file (png, svg or pdf).
    dpi : int, default 120
        Resolution of a raster format.
    tight : bool, default True
        Crop the figure to its artists (``bbox_inches="tight"``).

    Raises
    ------
    OSError
        As :func:`write_bytes` (an existing file is then unchanged).
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lstrip(".").lower() or "png"
    buf = io.BytesIO()
    fig.savefig(buf, format=ext, dpi=dpi, bbox_inches="tight" if tight else None)
    write_bytes(path, buf.getbuffer())
