"""Draw the drop of the three runs side by side at their last dump: ``python plot_drop.py DIR ...``.

Each DIR holds the ``drop.dump`` of one run of in.oxidized_drop; particles are coloured by their
enabled skin bonds (``c_rp[2]``, compute rheo/property/atom nbond/shell).  Writes drop.png.
"""

import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from pshell.io.dumpfile import read_dump  # noqa: E402


def main(dirs):
    fig, axes = plt.subplots(len(dirs), 1, figsize=(9, 2.2 * len(dirs)), sharex=True)
    for ax, d in zip(axes, dirs):
        step, cols, rows = read_dump(f"{d}/drop.dump")[-1]
        x, y, nb = rows[:, cols.index("x")], rows[:, cols.index("y")], rows[:, cols.index("c_rp[2]")]
        sc = ax.scatter(x, y, c=nb, s=6, cmap="viridis", vmin=0, vmax=4)
        ax.set_aspect("equal")
        ax.set_ylim(-1, 20)
        ax.set_title(f"{d}: step {step}, spread {x.max() - x.min():.1f}", fontsize=9)
    fig.colorbar(sc, ax=axes, label="enabled skin bonds per particle", shrink=0.8)
    axes[-1].set_xlabel("x")
    fig.savefig("drop.png", dpi=110, bbox_inches="tight")


if __name__ == "__main__":
    main(sys.argv[1:])
