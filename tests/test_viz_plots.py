"""Tests of ffspace.viz.plots: every figure is written, with labelled axes."""

from __future__ import annotations

import numpy as np

from ffspace.space.motion import PlanarMotion
from ffspace.viz import plots


def _motion(label, scale=1.0):
    t = np.linspace(0, 4, 201)
    n = t.size
    q = np.zeros((n, 5))
    q[:, 2] = scale * 0.06 * (1 - np.cos(np.pi * t / 4)) / 2
    tau = np.column_stack([3 * np.cos(t), -3 * np.sin(t)])
    ee = np.column_stack([1.5 + 0.1 * t, 1.0 - 0.2 * t])
    return PlanarMotion(t=t, q=q, v=np.zeros((n, 5)), tau=tau, a=np.zeros((n, 5)), tau_r=-tau[:, 0],
                         tau_r_com=0.5 * tau[:, 1], ee_xy=ee, label=label)


def test_all_figures_are_written(tmp_path):
    opt, base, other = _motion("shoulder"), _motion("baseline", 1.2), _motion("effort", 0.8)
    written = plots.write_paper_figures(tmp_path, opt, base, others=[other],
                                        joint_names=["shoulder", "elbow"], tau_max=[3.0, 3.0])
    assert set(written) == set(plots.FIGURE_FILES)
    for key, path in written.items():
        assert path.name == plots.FIGURE_FILES[key]
        assert path.read_bytes()[:4] == b"\x89PNG"


def test_without_baseline_figures_6_7_are_skipped(tmp_path):
    written = plots.write_paper_figures(tmp_path, _motion("shoulder"))
    assert set(written) == {"fig2", "fig3", "fig4", "fig5"}


def test_axes_carry_units(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    labels = []
    real_close = plt.close

    def capture(fig=None):
        if fig is not None and hasattr(fig, "axes"):
            for ax in fig.axes:
                labels.append((ax.get_xlabel(), ax.get_ylabel()))
        real_close(fig)

    monkeypatch.setattr(plt, "close", capture)
    plots.write_paper_figures(tmp_path, _motion("a"), _motion("baseline"), others=[_motion("b")])
    assert len(labels) == 7
    for xlabel, ylabel in labels:
        assert "(" in xlabel and xlabel.endswith(")"), xlabel
        assert "(" in ylabel and ylabel.endswith(")"), ylabel
        assert any(u in ylabel for u in ("(N m)", "(rad)", "(m)")), ylabel


def test_far_torque_bounds_do_not_flatten_the_curves():
    from ffspace.viz.plots import visible_bounds

    # SO-ARM100: 0.02 N m torques, 35 N m limits -- not drawn; the paper's 3 N m at 3 N m -- drawn
    assert visible_bounds([35.0], 0.02) == []
    assert visible_bounds([3.0], 3.0) == [3.0]
    assert visible_bounds([1.0, 100.0], 0.5) == [1.0]
    assert visible_bounds([5.0], 0.0) == [5.0]
