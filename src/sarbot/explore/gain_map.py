"""Map kernels of the information-gain strategies: the unknown area around each cell (a disc count by FFT
convolution, ``convolve_same``) and the unknown space behind the walls seen so far (``behind_walls``)."""

from __future__ import annotations

from collections.abc import Hashable
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
from scipy import fft

from sarbot.core.grid import FREE, OCCUPIED, UNKNOWN, distance_to


def convolve_same(
    image: npt.NDArray[np.float32], kernel: npt.NDArray[np.float32], kernel_key: Hashable | None = None
) -> npt.NDArray[np.float64]:
    """2-D convolution by FFT, the central part of the image's size: ``scipy.signal.fftconvolve(image, kernel,
    "same")`` to the last bit (the same transforms and padding), without importing scipy.signal (some 36 MB of
    memory in a mission process for this one function). With a ``kernel_key`` (which names the kernel) the
    kernel's transform is kept for the next call of that padded size: a third of the work, once per second."""
    shape = [image.shape[k] + kernel.shape[k] - 1 for k in range(2)]
    fshape = [fft.next_fast_len(n, True) for n in shape]
    spectrum = _kernel_spectrum(kernel, kernel_key, tuple(fshape))
    full = fft.irfftn(fft.rfftn(image, fshape) * spectrum, fshape)[: shape[0], : shape[1]]
    j0, i0 = ((shape[k] - image.shape[k]) // 2 for k in range(2))
    return np.array(full[j0 : j0 + image.shape[0], i0 : i0 + image.shape[1]])


_SPECTRA: dict[tuple[Hashable, tuple[int, ...]], npt.NDArray[np.complexfloating[Any, Any]]] = {}


def _kernel_spectrum(
    kernel: npt.NDArray[np.float32], key: Hashable | None, fshape: tuple[int, ...]
) -> npt.NDArray[np.complexfloating[Any, Any]]:
    if key is None:
        return np.asarray(fft.rfftn(kernel, fshape))
    if (key, fshape) not in _SPECTRA:
        if len(_SPECTRA) >= 8:  # a map that grows changes the padded size now and then
            _SPECTRA.clear()
        _SPECTRA[(key, fshape)] = np.asarray(fft.rfftn(kernel, fshape))
    return _SPECTRA[(key, fshape)]


def behind_walls(data: npt.NDArray[np.int8], pocket_cells: int = 15) -> npt.NDArray[np.bool_]:
    """Unknown cells nearer to an occupied cell than to every free cell (the nearest-known-cell split of the
    unknown region; two distance transforms), less the pockets: the unknown cells that a morphological closing
    of the known cells with a disc of radius ``pocket_cells`` fills. What is left is the space behind the walls
    seen so far. A pocket is unknown space with known cells on both sides, such as the shadow a LiDAR leaves
    behind an object (up to twice the radius wide); behind a wall, known cells lie on one side only."""
    occupied = data == OCCUPIED
    if not occupied.any():
        return np.zeros(data.shape, dtype=bool)
    unknown = data == UNKNOWN
    split = unknown & (distance_to(occupied) < distance_to(data == FREE))
    if pocket_cells > 0 and split.any():
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * pocket_cells + 1, 2 * pocket_cells + 1))
        known = (~unknown).astype(np.uint8)
        # pad so that the grid's edge counts as unknown (the closing's erosion would otherwise see it as known)
        pad = pocket_cells + 1
        closed = cv2.morphologyEx(
            cv2.copyMakeBorder(known, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0), cv2.MORPH_CLOSE, disc
        )[pad:-pad, pad:-pad]
        split &= closed == 0
    return np.asarray(split)
