"""The paper's figures from real (short) runs of both engines, and the demo's table."""
import numpy as np
import pytest

from reference_solver.params import make_params
from vcrw_mj.studies import figures
from vcrw_mj.studies.demo import table

PNG_MAGIC, PDF_MAGIC = b"\x89PNG\r\n\x1a\n", b"%PDF"


def test_dls_intervals_are_the_spans_with_two_loaded_feet():
    t = np.linspace(0.0, 1.0, 11)
    normal = np.zeros((11, 8))
    normal[:, 0] = 5.0                 # one foot always loaded
    normal[3:5, 1] = 2.0               # a second one at t = 0.3, 0.4
    normal[8:, 1] = 2.0                # and from t = 0.8 to the end
    np.testing.assert_allclose(figures.dls_intervals(t, normal), [(0.3, 0.5), (0.8, 1.0)])


@pytest.fixture(scope="module")
def runs():
    return {(m, e): figures.engine_run(m, e, make_params(m), 3.0)
            for m in ("vcrw2", "vcrw3") for e in figures.ENGINES}


def _valid(paths):
    for p in paths:
        head = open(p, "rb").read(8)
        assert head.startswith(PNG_MAGIC if p.endswith(".png") else PDF_MAGIC), p


def test_time_series_steps_and_stick_figures(runs, tmp_path):
    pair = [runs["vcrw2", e] for e in figures.ENGINES]
    _valid(figures.fig_time_series(pair, str(tmp_path), "fig3_02", "VCRW2", t_max=3.0))
    p3 = make_params("vcrw3")
    three = [runs["vcrw3", e] for e in figures.ENGINES]
    assert all(s.energy_input > 0 for r in three for s in r.steps)
    _valid(figures.fig_steps(three, str(tmp_path), "fig4_02", "VCRW3",
                             p3.total_mass("vcrw3"), p3.g))
    _valid(figures.fig_stick(three[0], p3, str(tmp_path), "fig4_03", "VCRW3"))
    assert len(list(tmp_path.iterdir())) == 6


def test_demo_table_reports_relative_differences():
    from reference_solver.records import GaitResult, Step
    ref = GaitResult("vcrw1", "reference", "cycle", {"slope": 0.1},
                     [Step(0.0, 0.5, 0.25, 0.05, 40.0, 0.3)])
    mj = GaitResult("vcrw1", "mujoco", "simulate", {"slope": 0.1},
                    [Step(0.0, 0.49, 0.25, 0.05, 40.0, 0.3)])
    text = table([{"model": "vcrw1", "reference": ref, "mujoco": mj}])
    assert "-2.00 %" in text            # T: 0.49 against 0.5
    assert "+2.04 %" in text            # V: 0.25/0.49 against 0.25/0.5


def test_sweep_plot_draws_an_overlay_on_matching_curves(tmp_path):
    """A second engine's rows land on the curve with the same b, even when the two CSV
    files printed b with different digits."""
    from vcrw_mj.studies.sweep_plot import _same, plot_sweep
    assert _same((0.22000000000000003,), (0.22,)) and not _same((0.22,), (0.24,))
    base = dict(model="vcrw2", status="walking", floquet_max=0.6,
                **make_params("vcrw2").as_dict("vcrw2"))
    rows = [dict(base, b=b, slope=s, T=0.5 - s, S=0.23, V=0.23 / (0.5 - s))
            for b in (0.2, 0.3) for s in (0.1, 0.12, 0.14)]
    overlay = [dict(r, b=r["b"] + 1e-12, T=r["T"] * 0.99) for r in rows[::2]]
    paths = plot_sweep(rows, [], "slope", [str(tmp_path / "s.png"), str(tmp_path / "s.pdf")],
                       overlay=overlay, overlay_label="other engine")
    _valid(paths)
    plain = plot_sweep(rows, [], "slope", [str(tmp_path / "plain.png")])
    assert open(plain[0], "rb").read() != open(paths[0], "rb").read()
