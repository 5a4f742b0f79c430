"""Figures of a detector evaluation (``sarbot eval-detector --plots DIR``): the precision-recall curve of each
class at IoU 0.5 (its area is the class's AP50) and the confusion matrix at the robot's confidence threshold,
normalised per true class as ultralytics draws it, with the counts written in the cells."""

from __future__ import annotations

import os

import numpy as np
import numpy.typing as npt

from sarbot.viz.maps import save_figure

FloatArray = npt.NDArray[np.float64]


def save_pr_curves(path: str | os.PathLike[str], curves: dict[str, tuple[FloatArray, FloatArray]], title: str) -> None:
    """One line per class: precision against recall, with AP50 in the legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sarbot.perception.evaluate import average_precision

    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    for name, (rec, prec) in curves.items():
        if len(rec) == 0:
            continue
        envelope = np.flip(np.maximum.accumulate(np.flip(prec)))  # the monotone envelope the AP integrates
        ax.plot(np.concatenate([[0.0], rec]), np.concatenate([[envelope[0]], envelope]),
                label=f"{name} (AP50 {average_precision(rec, prec):.3f})")  # fmt: skip
    ax.set(xlim=(0, 1), ylim=(0, 1.02), xlabel="recall", ylabel="precision", title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left")
    save_figure(fig, path)
    plt.close(fig)


def save_confusion(path: str | os.PathLike[str], matrix: npt.NDArray[np.int64], names: list[str], title: str) -> None:
    """The (C + 1) x (C + 1) confusion matrix, rows predicted, columns true, the last of each the background."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [*names, "background"]
    cols = matrix.sum(axis=0, keepdims=True)
    norm = np.divide(matrix, cols, out=np.zeros(matrix.shape), where=cols > 0)
    fig, ax = plt.subplots(figsize=(1.3 * len(labels) + 2, 1.1 * len(labels) + 1.5))
    im = ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    for i in range(matrix.shape[0]):
        for j in range(matrix.shape[1]):
            ax.text(
                j, i, str(int(matrix[i, j])), ha="center", va="center", color="white" if norm[i, j] > 0.5 else "black"
            )
    ax.set_xticks(range(len(labels)), labels)
    ax.set_yticks(range(len(labels)), labels)
    ax.set(xlabel="true", ylabel="predicted", title=title)
    fig.colorbar(im, ax=ax, fraction=0.046, label="share of the true class")
    save_figure(fig, path)
    plt.close(fig)
