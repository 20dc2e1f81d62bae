"""MuJoCo's contact settings (vcrw_mj.engine.contact): versions by name, the rules of
event-aware stepping's fields, and a published number reproduced from its version."""
import pytest

from reference_solver.errors import ParameterError
from reference_solver.params import make_params
from vcrw_mj.engine import contact as C


def test_published_versions_by_name():
    assert C.by_name("mj-contact-2") is C.CONTACT_V2
    assert C.by_name("mj-contact-1") is C.CONTACT_V1
    assert C.by_name(C.DEFAULT.version) is C.DEFAULT
    assert C.DEFAULT.version not in ("mj-contact-1", "mj-contact-2")
    with pytest.raises(ParameterError, match="mj-contact-2"):
        C.by_name("mj-contact-9")


def test_from_values_starts_from_the_named_version():
    c = C.from_values({"version": "mj-contact-2", "timestep": 5e-4})
    assert c.version.startswith("mj-contact-2+")
    assert c.integrator == "rk4" and c.timestep == 5e-4
    assert C.from_values({}) is C.DEFAULT
    # a walker's own default is the base: VCRW3's closed loop keeps its split step
    v3 = C.from_values({"timestep": 2.5e-4}, "vcrw3")
    assert v3.version.startswith(C.CLOSED_LOOP_DEFAULT.version + "+")
    assert v3.integrator == C.CLOSED_LOOP_DEFAULT.integrator
    assert C.from_values({}, "vcrw2") is C.DEFAULT
    assert C.parse_setting("version=mj-contact-1") == ("version", "mj-contact-1")
    assert C.is_setting("version=mj-contact-1")


def test_a_uniform_version_stays_uniform_when_its_timestep_changes():
    c = C.CONTACT_V2.with_values(timestep=2.5e-4)
    assert c.timesteps == (2.5e-4,)
    d = C.DEFAULT.with_values(timestep=5e-4)           # event-aware: 0.5 to 2 ms
    assert d.timesteps == (5e-4, 1e-3, 2e-3)


@pytest.mark.parametrize("values", [dict(timestep_max=3e-3), dict(timestep_max=1e-4),
                                    dict(event_fraction=0.0), dict(event_hold=-1e-3),
                                    dict(smooth_dampratio=0.0), dict(iterations=2.5),
                                    dict(iterations=0), dict(iterations=True),
                                    dict(noslip_iterations=-1)])
def test_bad_stepping_settings_are_refused(values):
    with pytest.raises(ParameterError):
        C.DEFAULT.with_values(**values)


def test_effective_time_constant_is_mujocos_refsafe_rule():
    assert C.CONTACT_V2.effective_timeconst == 2e-3
    assert C.CONTACT_V2.with_values(timeconst=1e-3).effective_timeconst == 2e-3
    assert C.DEFAULT.effective_timeconst == max(C.DEFAULT.timeconst, 2 * C.DEFAULT.timestep)


def test_mj_contact_2_reproduces_its_published_step_period():
    """docs/contact_settings.md published for mj-contact-2 (vcrw2, Table I, mu = 10,
    against the no-slip cycle T = 0.49728 s): -0.64 %, T = 0.4941 s. The version by
    name gives it again within 0.015 % (20 s of walking instead of 100: the start has
    decayed; the standalone model files' new qpos0 and joint refs moved it by 0.009 %)."""
    from vcrw_mj import engine
    p = make_params("vcrw2").with_values(mu=10.0)
    g = engine.gait_batch("vcrw2", [p], nthread=1, contact=C.by_name("mj-contact-2"),
                          warmup=20.0)[0]
    assert g.step_period / 0.49728 - 1 == pytest.approx(-0.0064, abs=1.5e-4)
