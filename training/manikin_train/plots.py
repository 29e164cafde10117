"""`python -m manikin_train plot-error --models manikin-s,direct,heuristic <track.json> --out docs/figures/x.svg`:
per-frame mean joint error (cm) over time of one clip for each model, streamed online as in
`eval` (matplotlib, SVG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .evaluate import predict_sequence, resolve_model, tracks_frame_set


def error_over_time(models: list[str], track: Path, out: Path, fps: float = 30.0) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fs = tracks_frame_set([Path(track)], fps, 1.6715)
    ex = fs.clip(0)
    fig, ax = plt.subplots(figsize=(8, 3.2), dpi=100)
    summary = {}
    for name in models:
        wp, _ = predict_sequence(resolve_model(name), ex, fs.offsets[0], float(fs.scale[0]))
        err = np.linalg.norm(wp - ex["joint_positions"], axis=-1).mean(-1) * 100
        t = np.arange(len(err)) / fps
        ax.plot(t, err, label=f"{name} (mean {err.mean():.2f} cm)", linewidth=1.4)
        summary[name] = float(err.mean())
    ax.set_xlabel("time (s)")
    ax.set_ylabel("mean joint error (cm)")
    ax.set_title(f"{Path(track).name.replace('.track.json', '')}: error over time, online")
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format="svg")
    plt.close(fig)
    return {"out": str(out), "mean_cm": summary}
