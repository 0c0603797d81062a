"""The fidelity comparison: identities (a run against itself), known offsets and delays, the
derived explanations, the written files, and the ideal MuJoCo platform against the ODE."""

import dataclasses
import json

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco import compare, ode
from mm_mujoco.results import load_run, write_run

OFFSET = np.array([0.0, 0.3])  # [m]
DELAY = 1.0  # [s]


@pytest.fixture(scope="module")
def ode_run():
    return ode.simulate(mm.load_scenario())


def _fake(run, *, state=None, t=None, extra=None, hold=0):
    """A stand-in 'MuJoCo' run: the ODE run's arrays, delayed by ``hold`` samples at the start
    (the robot held at its initial state), with ``state``/``extra`` replaced."""

    def delay(a):
        return np.concatenate([np.repeat(a[:1], hold, axis=0), a]) if hold else a

    state = delay(run.state if state is None else state)
    dt = run.scenario.sim.output_dt
    t = delay(run.t) + hold * dt if t is None else t
    if hold:
        t[:hold] = dt * np.arange(hold)
    return dataclasses.replace(
        run, backend="mujoco", t=t, state=state, u=delay(run.u), L=delay(run.L),
        Ldot=delay(run.Ldot), minima=delay(run.minima), extra_arrays=extra or {},
        extra_summary={"platform": "fake"},
    )  # fmt: skip


def test_a_run_against_itself_gives_zero_everywhere(ode_run):
    r = compare.compare_runs(ode_run, ode_run)
    errors = [r[k][m] for k in ("ee_error", "platform_error", "heading_error")
              for m in ("rms", "max", "end")]  # fmt: skip
    paths = [r["path"][k][m] for k in ("ee", "platform") for m in ("frechet", "hausdorff")]
    lag = [r["lag"][k] for k in ("median_s", "p90_abs_s", "off_path_median_m", "off_path_max_m")]
    values = errors + paths + lag + list(r["final_position_difference"].values())
    assert values == [0.0] * len(values)
    assert r["outcome"]["agree"] and r["timing"]["arrival_time_ratio"] == 1.0
    assert r["ee_error"]["t_overlap"] == pytest.approx(ode_run.t_final)
    assert r["min_avoidance"] == {f: {"ode": v["ode"], "mujoco": v["ode"]}
                                  for f, v in r["min_avoidance"].items()}  # fmt: skip
    assert r["lyapunov"]["mujoco"] == r["lyapunov"]["ode"] and r["episodes"] == []
    # re-synchronised: the same model from its own samples, equal to the solver's tolerance
    assert r["resync"]["count"] == compare.RESYNC_COUNT
    assert r["resync"]["stats"]["ee"]["max"] < 1e-5


def test_a_constant_offset_gives_the_offset(ode_run):
    shifted = ode_run.state.copy()
    shifted[:, :2] += OFFSET  # moves the whole robot: every body centre shifts too
    r = compare.compare_runs(ode_run, _fake(ode_run, state=shifted), resync_count=0)
    d = float(np.hypot(*OFFSET))
    assert [r["ee_error"][k] for k in ("rms", "max", "end")] == pytest.approx([d] * 3)
    assert r["path"]["ee"]["frechet"] == pytest.approx(d)
    assert r["path"]["platform"]["frechet"] == pytest.approx(d)
    assert r["final_position_difference"]["platform"] == pytest.approx(d)
    assert r["path"]["ee"]["hausdorff"] <= d + 1e-12
    assert r["heading_error"]["max"] == 0.0


def test_a_delay_is_a_lag_on_the_same_path(ode_run):
    hold = round(DELAY / ode_run.scenario.sim.output_dt)
    r = compare.compare_runs(ode_run, _fake(ode_run, hold=hold), resync_count=0)
    arrival = r["timing"]["arrival_time"]["ode"]
    assert r["timing"]["arrival_time_ratio"] == pytest.approx((arrival + DELAY) / arrival)
    assert r["lag"]["median_s"] == pytest.approx(DELAY, abs=0.02)
    assert r["path"]["ee"]["frechet"] < 1e-9 and r["lag"]["off_path_max_m"] < 1e-9


def test_a_delay_is_explained_as_a_time_lag(ode_run):
    hold = round(DELAY / ode_run.scenario.sim.output_dt)
    r = compare.compare_runs(ode_run, _fake(ode_run, hold=hold), resync_count=0)
    assert r["episodes"], "a 1 s delay at several m/s must make a large deviation"
    assert all(ep["causes"][0]["cause"] == "time lag" for ep in r["episodes"])


def _window_extra(run, name, value, start, stop):
    """An extra array that is zero except ``value`` on samples with start ≤ t < stop."""
    inside = (run.t >= start) & (run.t < stop)
    if name == "nu_ref":
        nu = run.state[:, run.scenario.n + 3 :].copy()
        nu[inside, 0], nu[inside, 1] = 0.0, value  # turning on the spot
        return nu
    return np.where(inside, value, 0.0)


@pytest.mark.parametrize(
    ("name", "value", "cause"),
    [("nu_ref", 0.5, "turn limit"), ("lateral_slip", 0.3, "slip"),
     ("saturated", 1.0, "saturation"), ("contacts", 2.0, "contact")],
)  # fmt: skip
def test_an_indicator_during_a_deviation_is_named_its_cause(ode_run, name, value, cause):
    start, stop = 20.0, 30.0
    state = ode_run.state.copy()
    during = (ode_run.t >= start) & (ode_run.t < stop)
    state[during, 1] += 0.5  # a deviation across the path, not a delay
    extra = {name: _window_extra(ode_run, name, value, start, stop)}
    r = compare.compare_runs(ode_run, _fake(ode_run, state=state, extra=extra), resync_count=0)
    (episode,) = r["episodes"]
    assert episode["t_start"] == pytest.approx(start, abs=0.05)
    assert cause in [c["cause"] for c in episode["causes"]]


def test_steering_beyond_fraction_counts_turning_at_standstill(ode_run):
    nu = _window_extra(ode_run, "nu_ref", 0.5, 0.0, ode_run.t_final / 2)
    r = compare.compare_runs(ode_run, _fake(ode_run, extra={"nu_ref": nu}), resync_count=0)
    assert r["steering_beyond_fraction"]["mujoco"] == pytest.approx(0.5, abs=0.01)


def test_physics_summary_reads_slip_saturation_and_contacts(ode_run):
    t = ode_run.t
    slip = np.where(t < 10.0, 0.4, 0.0)
    extra = {"lateral_slip": slip, "saturated": np.stack([t < 5.0, t < 1.0], axis=1),
             "contacts": (t > 50.0).astype(int)}  # fmt: skip
    phys = compare.compare_runs(ode_run, _fake(ode_run, extra=extra), resync_count=0)["physics"]
    assert phys["lateral_slip_max"] == 0.4
    assert phys["lateral_slip_rms"] == pytest.approx(0.4 * np.sqrt(10.0 / t[-1]), rel=1e-3)
    assert phys["saturation_fraction"] == pytest.approx(5.0 / t[-1], rel=1e-2)
    assert phys["contact_samples"] == int(np.count_nonzero(t > 50.0))


def test_resync_skips_states_outside_the_domain(ode_run):
    state = ode_run.state.copy()
    state[:, ode_run.scenario.n + 3] = 2 * ode_run.scenario.v_max  # U1 < 0 everywhere
    res = compare.resynchronised_error(_fake(ode_run, state=state), count=5)
    assert res["count"] == 0 and res["skipped_outside_domain"] == 5


def test_comparison_files_can_be_redone_from_the_run_dirs(ode_run, tmp_path):
    fake = _fake(ode_run, hold=25)
    write_run(ode_run, tmp_path / "ode", figures=False)
    write_run(fake, tmp_path / "mujoco_wheeled", figures=False)
    data = compare.recompare(tmp_path, resync_count=3)
    stored = json.loads((tmp_path / "fidelity.json").read_text())
    direct = compare.compare_runs(ode_run, fake, resync_count=3)
    assert stored["platforms"]["wheeled"]["lag"] == pytest.approx(direct["lag"])
    assert data["platforms"]["wheeled"]["ee_error"] == pytest.approx(direct["ee_error"])
    assert "## wheeled: where and why" in (tmp_path / "fidelity.md").read_text()
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == sorted(compare.FIGURES)


def test_unknown_platform_is_a_config_error(tmp_path):
    with pytest.raises(mm.ConfigError, match="platform: 'tracked'"):
        compare.compare(mm.load_scenario({}), tmp_path, platforms=("wheeled", "tracked"))
