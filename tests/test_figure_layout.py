"""Figures that fit their image and say what they show, from real small runs (issue 14).

Three runs of the installed `evogen-dist` (conftest.TINY, no validation), made in parallel:
a quadruped with the per_joint prior (sharing.prior=mirrored: the deviations are freed at
generation round(0.6 * 3) = 2) under a long file name, a hexapod like it, and a mirrored
quadruped (no deviations, no switch).
"""

from __future__ import annotations

import csv
import io
import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import BIN, TINY, command
from evogen_dist.runlog import open_run

pytestmark = pytest.mark.integration  # figures of runs made by real evogen-dist jobs

LONG_NAME = "quadruped-per_joint-prior_mirrored-seed0-long-name"
RUNS = {  # file stem: overrides
    LONG_NAME: [],
    "hexapod": ["creature=hexapod"],
    "mirrored": ["sharing=mirrored"],
}
SWITCH = 2  # round(sharing.prior_fraction 0.6 * optimizer.max_generations 3)
POPSIZE = 6


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("layout")
    procs = [subprocess.Popen(command([*TINY, "validation.candidates=0", *overrides,
                                       f"run.path={root / stem}.h5"]),
                              cwd=root, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for stem, overrides in RUNS.items()]
    for proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    return root


def path_of(run_dir: Path, stem: str) -> str:
    return str(run_dir / f"{stem}.h5")


@pytest.fixture(scope="module")
def long_run(run_dir):
    with open_run(path_of(run_dir, LONG_NAME)) as logged:
        return logged


def laid_out(fig, tmp_path: Path, name: str):
    """Save `fig` as PNG the way the commands do (which closes it); returns the figure, on an
    Agg canvas again and drawn at its own dpi for measuring (the layout is in points, the same
    as saved at savefig.dpi), and the image."""
    import imageio.v3 as iio
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from evogen_dist.analysis import plotting

    (path,) = plotting.save(fig, tmp_path, name, ("png",))
    FigureCanvasAgg(fig)
    fig.draw_without_rendering()
    return fig, iio.imread(path)


def boxed_artists(fig) -> list[tuple[str, object]]:
    """(what, artist) of every title, axis label and legend of the figure."""
    found = [("suptitle", fig._suptitle)] if fig._suptitle is not None else []
    found += [("figure legend", legend) for legend in fig.legends]
    axes = [*fig.axes, *(child for ax in fig.axes for child in ax.child_axes)]
    for k, ax in enumerate(axes):
        if not ax.get_visible():
            continue
        found += [(f"axes {k} title", ax.title), (f"axes {k} x label", ax.xaxis.label),
                  (f"axes {k} y label", ax.yaxis.label)]
        if ax.get_legend() is not None:
            found.append((f"axes {k} legend", ax.get_legend()))
    return [(what, a) for what, a in found
            if a.get_visible() and (not hasattr(a, "get_text") or a.get_text())]


def assert_fits(fig, image: np.ndarray) -> list[str]:
    """Every title, axis label and legend lies inside the saved image, which is the whole
    figure (no cropping that would hide an artist outside it); returns what was checked."""
    width, height = fig.get_size_inches() * fig.dpi
    assert image.shape[:2] == (round(fig.get_figheight() * 150),
                               round(fig.get_figwidth() * 150))  # savefig.dpi
    renderer = fig.canvas.get_renderer()
    artists = boxed_artists(fig)
    for what, artist in artists:
        box = artist.get_window_extent(renderer)
        assert box.x0 >= -1 and box.y0 >= -1 and box.x1 <= width + 1 and box.y1 <= height + 1, (
            f"{what} {getattr(artist, 'get_text', lambda: '')()!r} at {box} is outside the "
            f"{width:.0f} x {height:.0f} figure")
    return [what for what, _ in artists]


def switch_lines(ax) -> list:
    return [line for line in ax.get_lines() if line.get_label().startswith("deviations freed")]


# -- every figure fits its image -------------------------------------------------------------


def test_every_figure_s_titles_and_legends_fit_the_saved_image(long_run, tmp_path):
    from evogen_dist.analysis import figures, runs
    from evogen_dist.analysis.body import body_of

    cfg = runs.config(long_run)
    body = body_of(long_run, cfg)
    switch = figures.prior_switch(long_run, cfg, body)
    made = {
        "convergence": figures.convergence(long_run, cfg, switch),
        "terms_sigma": figures.terms_sigma(long_run, cfg, switch),
        "trajectories": figures.trajectories(long_run, cfg, body),
        "signal_family": figures.signal_family(cfg.signal),
        "signal_map": figures.signal_map(cfg.signal),
    }
    for name, fig in made.items():
        checked = assert_fits(*laid_out(fig, tmp_path, name))
        legends = sum(what.endswith("legend") for what in checked)
        assert legends == {"terms_sigma": 3, "trajectories": 4, "signal_map": 0}.get(name, 1)
    title = made["convergence"].axes[0].get_title().splitlines()
    assert title[0] == "CMA-ES convergence" and title[1].startswith(f"{LONG_NAME}: quadruped")


def test_compare_convergence_legend_and_title_fit(run_dir, tmp_path):
    from evogen_dist.analysis import compare

    paths = [path_of(run_dir, stem) for stem in RUNS]
    by = ("creature.name", "sharing.mode", "creature.kp_scale", "optimizer.popsize")
    for keys in (None, by):
        result = compare.compare(paths, by=keys)
        fig, image = laid_out(compare.convergence_figure(result), tmp_path, "convergence")
        assert "figure legend" in assert_fits(fig, image)
        labels = [t.get_text() for t in fig.legends[0].get_texts()]
        assert sum(label.endswith("(1 run)") for label in labels) == len(result.groups) == 3


# -- the prior switch ------------------------------------------------------------------------


def test_the_prior_switch_is_marked_at_its_generation(run_dir, long_run):
    from evogen_dist.analysis import figures, runs
    from evogen_dist.analysis.body import body_of

    cfg = runs.config(long_run)
    assert any(name.endswith(".deviation") for name in long_run.header.genome_names)
    assert round(cfg.sharing.prior_fraction * cfg.optimizer.max_generations) == SWITCH
    switch = figures.prior_switch(long_run, cfg, body_of(long_run, cfg))
    assert switch == SWITCH

    # between evaluation 12 (the held search's last) and 13 (the free search's first)
    (line,) = switch_lines(figures.convergence(long_run, cfg, switch).axes[0])
    np.testing.assert_array_equal(line.get_xdata(), [SWITCH * POPSIZE + 0.5] * 2)
    assert line.get_label() == f"deviations freed (gen {SWITCH})"
    fig = figures.terms_sigma(long_run, cfg, switch)
    for ax in fig.axes[:3]:  # costs, sigma, fallen: between generations 1 and 2
        (line,) = switch_lines(ax)
        np.testing.assert_array_equal(line.get_xdata(), [SWITCH - 0.5] * 2)
    assert "deviations freed (gen 2)" in [t.get_text() for t in fig.axes[1].get_legend().texts]

    with open_run(path_of(run_dir, "mirrored")) as mirrored:
        cfg = runs.config(mirrored)
        assert figures.prior_switch(mirrored, cfg, body_of(mirrored, cfg)) == 0
        assert not switch_lines(figures.convergence(mirrored, cfg, 0).axes[0])


def test_compare_marks_a_shared_switch_once_and_a_group_s_own_in_its_colour(run_dir):
    from evogen_dist.analysis import compare, plotting

    shared = compare.compare([path_of(run_dir, LONG_NAME), path_of(run_dir, "hexapod")])
    assert [r.prior_switch for g in shared.groups for r in g.runs] == [SWITCH, SWITCH]
    (line,) = switch_lines(compare.convergence_figure(shared).axes[0])
    np.testing.assert_array_equal(line.get_xdata(), [SWITCH * POPSIZE + 0.5] * 2)
    assert line.get_color() == plotting.PRIOR_SWITCH

    mixed = compare.compare([path_of(run_dir, LONG_NAME), path_of(run_dir, "mirrored")])
    assert [g.settings["sharing.mode"] for g in mixed.groups] == ["mirrored", "per_joint"]
    ax = compare.convergence_figure(mixed).axes[0]
    (line,) = switch_lines(ax)
    per_joint_curve = next(c for c in ax.get_lines() if c.get_label().startswith("per_joint"))
    assert line.get_color() == per_joint_curve.get_color()


# -- compare's table and its grouping keys ---------------------------------------------------


def test_one_run_groups_show_the_value_without_a_spread(run_dir, tmp_path):
    from evogen_dist.analysis import compare

    result = compare.compare([path_of(run_dir, LONG_NAME), path_of(run_dir, "hexapod")])
    rows = [line for line in result.markdown.splitlines() if line.startswith("| ")][1:]
    assert len(rows) == 2 and all("±" not in row for row in rows), rows
    cost = {g.settings["creature.name"]: g.runs[0].final_cost for g in result.groups}
    assert f"| quadruped | 1 | 1 finished | {cost['quadruped']:.4g} |" in result.markdown
    for row in csv.DictReader(io.StringIO(compare.to_csv(result))):
        assert row["final_cost_std"] == "" and row["distance_m_std"] == ""
        assert float(row["final_cost_mean"]) == cost[row["creature.name"]]

    twin = tmp_path / "twin.h5"  # two runs in one group: a spread again
    shutil.copy(path_of(run_dir, LONG_NAME), twin)
    pooled = compare.compare([path_of(run_dir, LONG_NAME), str(twin)])
    assert "| all runs | 2 | 2 finished |" in pooled.markdown and " ± 0" in pooled.markdown
    (row,) = csv.DictReader(io.StringIO(compare.to_csv(pooled)))
    assert float(row["final_cost_std"]) == 0.0


def test_grouping_keys_leave_out_a_creature_s_own_defaults(run_dir):
    from evogen_dist.analysis import compare
    from evogen_dist.analysis.runs import flat_config, load

    def differing(*stems: str) -> set[str]:
        configs = [flat_config(load(path_of(run_dir, s))) for s in stems]
        return {k for k in configs[0] if configs[0][k] != configs[1].get(k)}

    # hexapod.yaml sets kp_scale 8, the quadruped keeps the schema's 4; nobody set it
    assert {"creature.name", "creature.kp_scale"} <= differing(LONG_NAME, "hexapod")
    assert compare.compare([path_of(run_dir, LONG_NAME),
                            path_of(run_dir, "hexapod")]).keys == ("creature.name",)
    # per_joint.yaml sets prior: mirrored, mirrored.yaml keeps the schema's none
    assert {"sharing.mode", "sharing.prior"} <= differing(LONG_NAME, "mirrored")
    assert compare.compare([path_of(run_dir, LONG_NAME),
                            path_of(run_dir, "mirrored")]).keys == ("sharing.mode",)


def test_grouping_keys_keep_a_key_varied_within_one_choice():
    from evogen_dist.analysis.compare import grouping_keys

    configs = [{"creature.name": "quadruped", "creature.kp_scale": "4.0", "seed": "0"},
               {"creature.name": "quadruped", "creature.kp_scale": "2.0", "seed": "1"},
               {"creature.name": "hexapod", "creature.kp_scale": "8.0", "seed": "0"}]
    assert grouping_keys(configs, None) == ("creature.kp_scale", "creature.name")
    assert grouping_keys(configs[::2], None) == ("creature.name",)
    assert grouping_keys(configs[::2], ("creature.kp_scale",)) == ("creature.kp_scale",)
    other_group = [{**c, "optimizer.popsize": str(12 * (k + 1))}
                   for k, c in enumerate(configs[::2])]
    assert grouping_keys(other_group, None) == ("creature.name", "optimizer.popsize")
    # feedback.law follows the creature by default (by_creature), unless one creature varies it
    laws = [{"creature.name": "quadruped", "feedback.law": "reflex"},
            {"creature.name": "hexapod", "feedback.law": "open_loop"}]
    assert grouping_keys(laws, None) == ("creature.name",)
    assert grouping_keys([*laws, {"creature.name": "quadruped", "feedback.law": "open_loop"}],
                         None) == ("creature.name", "feedback.law")


# -- the signal map's symmetry ---------------------------------------------------------------


@pytest.mark.parametrize("regulator", ["atanh", "asinh", "power"])
def test_the_signal_map_states_its_true_symmetry(regulator):
    from evogen_dist import signals
    from evogen_dist.analysis import figures
    from evogen_dist.analysis.plotting import plt
    from evogen_dist.config import SignalConfig

    signal = SignalConfig(regulator=regulator)
    period = 1.0  # omega = 2 pi rad/s, as in the figure
    t = np.linspace(0.0, 2.0, 401)
    lam = np.linspace(-0.99, 0.99, 41)
    params = np.column_stack([np.ones_like(lam), np.full_like(lam, 2 * math.pi),
                              np.zeros_like(lam), lam])
    f = signals.evaluate(params, t, signal)  # (T, lambda)
    later = signals.evaluate(params, t + period / 2, signal)
    np.testing.assert_allclose(f[:, ::-1], -later, rtol=0, atol=1e-9)  # f(-l, t) = -f(l, t+T/2)
    assert np.abs(f[:, ::-1] - f).max() > 1.0  # and no mirror symmetry about lambda = 0

    fig = figures.signal_map(signal)
    title = fig.axes[0].get_title().replace("\n", " ")
    plt.close(fig)
    assert "f(−λ, t) = −f(λ, t + T/2)" in title and "symmetric about" not in title


# -- help ------------------------------------------------------------------------------------


@pytest.mark.parametrize("subcommand", ["video", "test", "view"])
def test_candidate_help_names_the_gait_as_the_default(subcommand):
    proc = subprocess.run([str(BIN / "evogen-analyze"), subcommand, "--help"],
                          capture_output=True, text=True, timeout=60,
                          env={**os.environ, "COLUMNS": "200"})
    assert proc.returncode == 0, proc.stderr
    text = " ".join(proc.stdout.split())
    assert "instead of the best" not in text
    assert "instead of the run's gait (its validated one, or its best if none passed)" in text
