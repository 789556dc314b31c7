"""Each figure's data beside it: save_figure writes the plotted coordinates as a plain CSV whose column names say
panel, series and axis (with its unit), and the book build learns which cell saved which figure."""

import csv
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pmdyn.plotting import FIGURE_LOG_ENV, figure_columns, plain, save_figure, write_figure_data  # noqa: E402


def _read(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_lines_of_two_panels_with_labels_units_and_padding(tmp_path):
    t = np.linspace(0.0, 1.0, 5)
    fig, (a, b) = plt.subplots(1, 2)
    a.plot(t, t**2, label="$e_1$")
    a.plot(t[:3], -t[:3])                     # unlabelled, shorter
    a.set_xlabel("$t$ (s)")
    a.set_ylabel(r"$\theta_1$ (rad)")
    a.set_title("position")
    b.semilogy(t, 1 + t, label="speed")
    b.set_xlabel("t (s)")
    header, table = _read(write_figure_data(fig, tmp_path / "f.csv"))
    plt.close(fig)
    assert header == ["position: e_1: t (s)", "position: e_1: theta_1 (rad)",
                      "position: line 2: t (s)", "position: line 2: theta_1 (rad)",
                      "b: speed: t (s)", "b: speed: y"]
    assert table.shape == (5, 6)
    np.testing.assert_array_equal(table[:, 1], t**2)            # repr precision: read back exactly
    np.testing.assert_array_equal(table[:3, 3], -t[:3])
    assert np.isnan(table[3:, 2:4]).all()                       # the shorter series padded
    np.testing.assert_array_equal(table[:, 5], 1 + t)


def test_scatter_bars_image_and_3d(tmp_path):
    fig = plt.figure()
    ax = fig.add_subplot(2, 2, 1)
    ax.scatter([1.0, 2.0], [3.0, 4.0], label="roots")
    bx = fig.add_subplot(2, 2, 2)
    bx.bar([0, 1, 2], [5.0, 6.0, 7.0])
    cx = fig.add_subplot(2, 2, 3)
    cx.imshow(np.array([[1.0, 2.0], [3.0, 4.0]]))
    dx = fig.add_subplot(2, 2, 4, projection="3d")
    dx.plot([0.0, 1.0], [0.0, 2.0], [0.0, 3.0], label="leg")
    dx.set_zlabel("z (m)")
    columns = dict(figure_columns(fig))
    plt.close(fig)
    np.testing.assert_array_equal(columns["a: roots: y"], [3.0, 4.0])
    np.testing.assert_array_equal(columns["b: bars 1: x"], [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(columns["b: bars 1: y"], [5.0, 6.0, 7.0])
    np.testing.assert_array_equal(columns["c: image 1: value"], [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(columns["c: image 1: column"], [0, 1, 0, 1])
    np.testing.assert_array_equal(columns["d: leg: z (m)"], [0.0, 3.0])


def test_same_names_are_numbered_and_gaps_are_nan():
    fig, ax = plt.subplots()
    ax.plot([0.0, 1.0], np.ma.masked_array([1.0, 2.0], mask=[False, True]), label="a")
    ax.plot([0.0, 1.0], [3.0, 4.0], label="a")
    columns = figure_columns(fig)
    plt.close(fig)
    assert [name for name, _ in columns] == ["a: x", "a: y", "a: x (2)", "a: y (2)"]
    assert np.isnan(columns[1][1][1])


def test_plain_labels():
    assert plain(r"$\dot{\theta}_1$ (rad/s)") == "dot theta_1 (rad/s)"
    assert plain(r"$\mathrm{det}\,J$") == "det J"
    assert plain("  two   spaces ") == "two spaces"


def test_save_figure_writes_svg_csv_and_the_build_log(tmp_path, monkeypatch):
    monkeypatch.setenv("PMDYN_FIGURES_DIR", str(tmp_path))
    log = tmp_path / "log.jsonl"
    monkeypatch.setenv(FIGURE_LOG_ENV, str(log))

    class Shell:
        execution_count = 8  # IPython counts the running cell (7) before running it

    monkeypatch.setattr("IPython.get_ipython", lambda: Shell())
    fig, ax = plt.subplots()
    ax.plot([0.0, 1.0], [2.0, 3.0])
    path = save_figure(fig, "fig-x-1-test")
    plt.close(fig)
    assert path == tmp_path / "fig-x-1-test.svg" and path.is_file()
    header, table = _read(tmp_path / "fig-x-1-test.csv")
    assert header == ["line 1: x", "line 1: y"] and table.tolist() == [[0.0, 2.0], [1.0, 3.0]]
    assert [json.loads(x) for x in log.read_text().splitlines()] == [{"name": "fig-x-1-test", "execution_count": 7}]


def test_no_log_outside_a_book_build(tmp_path, monkeypatch):
    monkeypatch.setenv("PMDYN_FIGURES_DIR", str(tmp_path))
    monkeypatch.delenv(FIGURE_LOG_ENV, raising=False)
    fig, ax = plt.subplots()
    ax.plot([0.0], [1.0])
    save_figure(fig, "f")
    plt.close(fig)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.csv", "f.svg"]


@pytest.mark.parametrize("bad", ["", "a,b"])
def test_header_quotes_commas(tmp_path, bad):
    fig, ax = plt.subplots()
    ax.plot([0.0], [1.0], label=bad or "_hidden")
    header, _ = _read(write_figure_data(fig, tmp_path / "f.csv"))
    plt.close(fig)
    assert header[0] == ("a,b: x" if bad else "line 1: x")


def test_a_shared_axis_gives_its_label_to_every_panel_and_names_are_utf8(tmp_path):
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True)
    top.plot([0.0, 1.0], [1.0, 2.0], label="α = 1 rad")
    bottom.plot([0.0, 1.0], [3.0, 4.0])
    bottom.set_xlabel("t (s)")
    path = write_figure_data(fig, tmp_path / "f.csv")
    plt.close(fig)
    header = path.read_bytes().decode("utf-8").splitlines()[0]
    assert header == "a: α = 1 rad: t (s),a: α = 1 rad: y,b: line 1: t (s),b: line 1: y"
