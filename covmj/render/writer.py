"""Frames to a video file, written atomically (``covmj.atomic``'s rules for a file made by an encoder).

The encoder writes into a temporary file made with ``mkstemp`` (``O_EXCL``: never through a planted link)
beside the target, named as covmj's temporaries are (``atomic.TEMP_PREFIX``, so a killed render's leftover
is recognised) and ending in the target's suffix (the encoder picks the format by it); ``close`` flushes
it to disk and renames it onto the target, ``abort`` or any failure removes it. A target that exists and
is not a regular file (a link, a device node, a folder) is refused before anything is written.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from covmj import atomic

SUFFIXES = (".mp4", ".gif")


def check_target(path: str | Path, what: str = "out") -> Path:
    """``path`` as a video target: a ``.mp4`` or ``.gif`` name, absent or a regular file (else a one-line ``ValueError``)."""
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise ValueError(f"{what}: expected a .mp4 or .gif file, got {str(path)!r}")
    atomic.check_regular(path, what)
    return path


class VideoWriter:
    """Frames to ``.mp4`` (H.264, streamed) or ``.gif`` (kept until ``close``), atomically (module docstring).

    Failures of the encoder are raised as one ``OSError`` naming the file, with the temporary removed.
    """

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path, self.fps = check_target(path), float(fps)
        self.gif = self.path.suffix.lower() == ".gif"
        self._frames: list[np.ndarray] = []
        self._mp4 = None
        self._tmp: Path | None = None

    def append(self, frame: np.ndarray) -> None:
        if self.gif:
            self._frames.append(frame)
            return
        if self._mp4 is None:
            import imageio.v2 as imageio

            tmp = self._temporary()
            self._mp4 = self._encoding(lambda: imageio.get_writer(
                tmp, fps=self.fps, codec="libx264", quality=7, macro_block_size=2, ffmpeg_log_level="error"))
        self._encoding(lambda: self._mp4.append_data(frame))

    def close(self) -> None:
        """Finish the file and move it onto ``path`` (nothing is written without frames)."""
        if self._mp4 is not None:
            mp4, self._mp4 = self._mp4, None
            self._encoding(mp4.close)
        if self.gif and self._frames:
            import imageio.v3 as iio

            tmp, frames = self._temporary(), self._frames
            self._frames = []
            self._encoding(lambda: iio.imwrite(tmp, np.stack(frames), duration=1000.0 / self.fps, loop=0))
        if self._tmp is not None:
            try:
                self._commit()
            except BaseException:
                self._remove()
                raise

    def abort(self) -> None:
        """Drop the temporary file; ``path`` is left as it was."""
        if self._mp4 is not None:
            mp4, self._mp4 = self._mp4, None
            try:
                mp4.close()
            except Exception:  # noqa: BLE001 (the file is dropped anyway)
                pass
        self._frames = []
        self._remove()

    def _temporary(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, suffix=f".partial{self.path.suffix}",
                                   prefix=f"{atomic.TEMP_PREFIX}{self.path.stem[:100]}.")
        os.close(fd)
        self._tmp = Path(tmp)
        return self._tmp

    def _commit(self) -> None:
        assert self._tmp is not None
        with open(self._tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(self._tmp, 0o666 & ~atomic.umask())  # mkstemp makes 0600
        atomic.check_regular(self.path, "out")  # again: something may have been put there meanwhile
        os.replace(self._tmp, self.path)
        self._tmp = None

    def _encoding(self, step):  # noqa: ANN001, ANN202 (a thunk and what it returns)
        """Run an encoder ``step``; on any failure remove the temporary and raise one ``OSError`` naming the video."""
        try:
            return step()
        except BaseException as err:
            self.abort()
            if not isinstance(err, Exception):
                raise  # an interrupt: as it came
            lines = str(err).strip().splitlines()
            cause = lines[0] if lines else type(err).__name__
            raise OSError(getattr(err, "errno", None), f"cannot write the video ({cause})", str(self.path)) from err

    def _remove(self) -> None:
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)
            self._tmp = None
