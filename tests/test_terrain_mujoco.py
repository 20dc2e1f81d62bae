"""Uneven ground in the MuJoCo engine: sigma = 0 is the flat slope bit for bit, the
height field is the profile, feet land on it, logs and the command line carry it,
and bad terrain input is one line and exit 2 with nothing written."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from reference_solver.geometry import SPOKES, feet
from reference_solver.params import make_params
from reference_solver.terrain import parse_terrain
from vcrw_mj import api, cli
from vcrw_mj.engine import heightfield, names
from vcrw_mj.engine.contact import DEFAULT
from vcrw_mj.engine import model as vm

ROUGH = "rough:sigma=0.003,corr=0.1,seed=5"


def test_sigma_zero_is_the_flat_slope_bit_for_bit():
    flat = api.simulate("vcrw2", 3.0, engine="mujoco")
    zero = api.simulate("vcrw2", 3.0, engine="mujoco", terrain="rough:sigma=0,corr=0.1,seed=8")
    for name in ("t", "q", "qd", "foot_force", "spring_length", "spring_force"):
        assert np.array_equal(getattr(flat.trajectory, name), getattr(zero.trajectory, name))
    assert [s.to_json() for s in flat.steps] == [s.to_json() for s in zero.steps]
    assert zero.terrain is None


def test_cli_json_of_sigma_zero_equals_flat(capsys):
    out = []
    for extra in ([], ["--terrain", "rough:sigma=0"]):
        assert cli.main(["gait", "vcrw1", "--engine", "mujoco", "--json", *extra]) == 0
        d = json.loads(capsys.readouterr().out)
        d.pop("wall_time_s")
        out.append(d)
    assert out[0] == out[1]


def test_height_field_samples_the_profile():
    p = make_params("vcrw2")
    prof = parse_terrain(ROUGH).profile(-1.0, 5.0)
    m = vm.build("vcrw2", p, terrain=prof)
    x, z = heightfield.grid(prof, DEFAULT.hfield_dx)
    size = m.hfield_size[0]
    data = m.hfield_data.reshape(2, -1)
    assert np.array_equal(data[0], data[1])
    # the field's surface, as MuJoCo holds it (float32), is the profile lowered by the
    # foot radius, so that a tip touches where the profile is
    floor, foot = m.geom(names.FLOOR), m.geom(names.foot_geom("1A"))
    surface = floor.pos[2] + data[0] * size[2]
    np.testing.assert_allclose(surface + foot.size[0], z, atol=1e-9)
    xs = floor.pos[0] + np.linspace(-size[0], size[0], len(x))
    np.testing.assert_allclose(xs, x, atol=1e-12)


def test_a_level_height_field_walks_as_the_plane(tmp_path):
    path = tmp_path / "level.csv"
    xs = np.linspace(-1.0, 12.0, 27)
    path.write_text("x,z\n" + "".join(f"{v!r},0.0\n" for v in xs.tolist()))
    plane = api.simulate("vcrw2", 6.0, engine="mujoco")
    field = api.simulate("vcrw2", 6.0, engine="mujoco", terrain=f"file:{path}")
    assert field.failure is None and len(field.steps) == len(plane.steps) >= 10
    Tp, Tf = (np.array([s.T for s in r.steps]) for r in (plane, field))
    # MuJoCo's height-field collision (libccd) against its plane collision: 0.2 %
    assert np.max(np.abs(Tf / Tp - 1)) < 2e-3


def test_feet_land_on_rough_ground():
    run = api.simulate("vcrw2", 6.0, engine="mujoco", terrain=ROUGH)
    assert run.failure is None and len(run.steps) >= 10
    tr, prof = run.trajectory, run.terrain
    p = make_params("vcrw2")
    landed = 0
    for ev in tr.events:
        if ev.kind != "touchdown":
            continue
        i = int(np.searchsorted(tr.t, ev.t))          # the samples around the event
        a, b = (feet(tr.q[j], p)[SPOKES.index(ev.spoke)] for j in (i - 1, i))
        w = (ev.t - tr.t[i - 1]) / (tr.t[i] - tr.t[i - 1])
        foot = (1 - w) * a + w * b
        # on the profile, to within the foot's travel in a sample's linear
        # interpolation (a 1 ms sample: micrometres)
        assert abs(foot[1] - prof.height(foot[0])) < 2e-5
        landed += 1
    assert landed >= 10


def test_log_and_scene_carry_the_ground(tmp_path):
    from mcap.reader import make_reader
    from test_mcap_log import _descriptors, decode
    from vcrw_mj.outputs import mcap_log
    run = api.simulate("vcrw1", 2.0, engine="mujoco", terrain=ROUGH)
    path = tmp_path / "r.mcap"
    mcap_log.write_run(run, path, plot_rate=0, scene_rate=5)
    back = mcap_log.read_log(path)
    lo, hi = run.terrain.extent
    x = np.linspace(lo, hi, 101)
    np.testing.assert_array_equal(back.terrain.height(x), run.terrain.height(x))
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schema = next(summary.schemas[c.schema_id] for c in summary.channels.values()
                      if c.topic == mcap_log.TOPIC_BODIES)
        desc = _descriptors(schema.data)
        _, _, msg = next(reader.iter_messages(topics=[mcap_log.TOPIC_BODIES]))
    ents = {e["id"][0]: e for e in decode(msg.data, schema.name, desc)["entities"]}
    floor = ents["floor"]
    assert "triangles" in floor and "cubes" not in floor
    pts = floor["triangles"][0]["points"]
    xz = np.array([[pt.get("x", [0.0])[0], pt.get("z", [0.0])[0]] for pt in pts])
    # the band is the profile under the walk
    assert len(xz) > 100
    np.testing.assert_allclose(xz[:, 1], run.terrain.height(xz[:, 0]), atol=1e-12)


def _vcrw(*args, cwd):
    return subprocess.run([sys.executable, "-m", "vcrw_mj", *args], capture_output=True,
                          text=True, cwd=cwd)


@pytest.mark.parametrize("spec, words", [
    ("rough:sigma=-0.01", "must not be negative"),
    ("rough:sigma=0.01,corr=-1", "must be positive"),
    ("rough:sigma=0.01,,", "malformed"),
    ("file:missing.csv", "does not exist"),
    ("file:bad.csv", "not two numbers"),
    ("file:nan.csv", "not finite"),
    ("file:short.csv", "too short for this walk"),
])
def test_bad_terrain_is_one_line_exit_2_nothing_written(tmp_path, spec, words):
    (tmp_path / "bad.csv").write_text("x,z\n0,0\n1,x\n2,0\n3,0\n")
    (tmp_path / "nan.csv").write_text("0,0\n1,nan\n2,0\n3,0\n")
    (tmp_path / "short.csv").write_text("-1,0\n0,0\n1,0\n1.5,0\n")
    r = _vcrw("simulate", "vcrw2", "--engine", "mujoco", "--duration", "5",
              "--terrain", spec, "--log", "run.mcap", "--video", "run.mp4", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and words in r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "run.mcap").exists() and not (tmp_path / "run.mp4").exists()


def test_terrain_needs_the_simulate_method(capsys):
    assert cli.main(["gait", "vcrw2", "--terrain", ROUGH]) == 2
    assert "--method simulate" in capsys.readouterr().err
