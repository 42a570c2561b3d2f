"""The charts show the numbers they are given: line data, bar heights in percent, no bar for a gap."""

from __future__ import annotations

import cv2
import pytest

from omnivla.plots import loss_figure, plot_metrics, save_png, success_bars, success_lines


def test_loss_figure_has_one_line_per_series_with_its_points():
    figure = loss_figure({"train/loss": ([0, 1, 2], [3.0, 2.0, 1.0]), "val/loss": ([2], [1.5])}, "loss")
    lines = figure.axes[0].get_lines()
    assert [line.get_label() for line in lines] == ["train/loss", "val/loss"]
    assert list(lines[0].get_ydata()) == [3.0, 2.0, 1.0] and list(lines[1].get_xdata()) == [2]
    with pytest.raises(ValueError, match="at least one point"):
        loss_figure({}, "empty")


def test_plot_metrics_reads_lightnings_csv(tmp_path):
    log = tmp_path / "metrics.csv"
    log.write_text("step,train/loss,val/loss\n0,2.0,\n5,1.0,\n5,,1.5\n")
    out = plot_metrics(log, tmp_path / "loss.png")
    image = cv2.imread(str(out))
    assert image is not None and image.shape[0] > 100
    (tmp_path / "empty.csv").write_text("step,train/loss\n")
    assert plot_metrics(tmp_path / "empty.csv", tmp_path / "none.png") is None


def test_bars_are_the_success_rates_in_percent_and_a_failed_cell_has_none(tmp_path):
    figure = success_bars(["thermal", "mmwave"], {"VLA-RGB": [0.28, None], "OmniVLA": [0.8, 0.84]}, "t")
    heights = sorted(round(p.get_height(), 6) for p in figure.axes[0].patches)
    assert heights == [28.0, 80.0, 84.0]
    assert figure.axes[0].get_ylim() == (0.0, 100.0)
    assert cv2.imread(str(save_png(figure, tmp_path / "bars.png"))) is not None


def test_lines_plot_success_against_the_swept_value():
    panels = {"thermal": {"OmniVLA": [(20, 0.5), (5, 0.2)], "VLA-RAW": [(5, 0.1), (20, 0.3)]}}
    figure = success_lines(panels, "demonstrations", "Fig. 6")
    line = figure.axes[0].get_lines()[0]
    assert list(line.get_xdata()) == [5, 20] and list(line.get_ydata()) == [20.0, 50.0]  # sorted by x
