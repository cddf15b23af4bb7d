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


def test_the_problem_s_bounds_and_target_are_drawn(tmp_path, monkeypatch):
    # the attitude bound the user stated, and the end-effector target, appear in the figures
    seen = {}
    finish = plots._finish

    def keep(fig, ax, path, title):
        seen[title] = ax
        return finish(fig, ax, path, title)

    monkeypatch.setattr(plots, "_finish", keep)
    marks = plots.FigureMarks(attitude_max_rad=0.02, attitude_final_max_rad=0.01, ee_target_xy=(1.9, 0.2))
    motion = _motion("effort")
    plots.plot_base_attitude(motion, tmp_path / "att.png", marks)
    plots.plot_end_effector_path([motion], tmp_path / "ee.png", marks)
    attitude, ee = seen["Base attitude displacement"], seen["End-effector path (o start, s end)"]
    levels = sorted(float(line.get_ydata()[0]) for line in attitude.get_lines() if line.get_color() == "tab:red")
    assert levels == [-0.02, 0.02]  # a planar base's attitude is signed: the path bound both ways
    labels = [h.get_label() for h in attitude.get_legend_handles_labels()[0]]
    assert "attitude_max" in labels and "attitude_final_max" in labels
    target = [line for line in ee.get_lines() if line.get_label() == "target"]
    assert len(target) == 1 and tuple(target[0].get_xydata()[0]) == (1.9, 0.2)
    # without marks, nothing of the kind
    plots.plot_base_attitude(motion, tmp_path / "att2.png")
    assert "attitude_max" not in [h.get_label() for h in seen["Base attitude displacement"].get_legend_handles_labels()[0]]
