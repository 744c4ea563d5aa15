import math

import numpy as np
import pytest

from vsc_force.exceptions import InvalidInput, ScenarioError, VscForceError
from vsc_force.model.disturbances import (
    CallableDisturbance,
    ConstantDisturbance,
    Disturbance,
    NoDisturbance,
    SineDisturbance,
    disturbance_from_spec,
)

TIMES = np.linspace(-3.0, 7.0, 2001)


def test_paper_disturbance_is_a_half_hertz_sine():
    d = disturbance_from_spec({"kind": "sine", "amplitude": [10.0, 10.0], "frequency": 0.5},
                              nv=2)
    assert isinstance(d, SineDisturbance)
    for t in (0.0, 0.25, 0.5, 1.0, 1.5, 2.3, 3.7):
        np.testing.assert_allclose(d(t), [10 * math.sin(math.pi * t)] * 2, atol=1e-12)
    np.testing.assert_array_equal(d.peak(), [10.0, 10.0])


def test_sine_per_joint_frequency_and_phase():
    d = SineDisturbance([1.0, -2.0, 3.0], frequency=[0.5, 1.0, 2.0], phase=[0.0, 0.3, -1.0])
    for t in (0.1, 0.77, 2.5):
        expected = [1.0 * math.sin(math.pi * t), -2.0 * math.sin(2 * math.pi * t + 0.3),
                    3.0 * math.sin(4 * math.pi * t - 1.0)]
        np.testing.assert_allclose(d(t), expected, atol=1e-12)
    np.testing.assert_array_equal(d.peak(), [1.0, 2.0, 3.0])


@pytest.mark.parametrize("dist", [
    SineDisturbance([10.0, -4.0], 0.5, phase=0.2),
    SineDisturbance([1.0, 2.0, 3.0], [0.3, 1.1, 2.0], phase=[0.0, 1.0, 2.0]),
    ConstantDisturbance([3.0, -1.5]),
    NoDisturbance(4),
])
def test_peak_bounds_every_entry_and_is_tight(dist: Disturbance):
    values = np.array([dist(t) for t in TIMES])
    assert values.shape == (len(TIMES), dist.nv)
    peak = dist.peak()
    assert peak.shape == (dist.nv,)
    assert np.all(np.abs(values) <= peak + 1e-12)
    np.testing.assert_allclose(np.abs(values).max(axis=0), peak, rtol=1e-3, atol=1e-12)


def test_constant_and_none():
    c = ConstantDisturbance([1.0, 2.0])
    np.testing.assert_array_equal(c(5.0), [1.0, 2.0])
    out = c(0.0)
    out[0] = 99.0  # a fresh array: the disturbance is not changed
    np.testing.assert_array_equal(c(0.0), [1.0, 2.0])
    assert not c.is_zero
    z = NoDisturbance(3)
    np.testing.assert_array_equal(z(1.0), np.zeros(3))
    assert z.is_zero and ConstantDisturbance([0.0, 0.0]).is_zero
    assert SineDisturbance([0.0], 1.0).is_zero


def test_scalar_is_repeated_on_every_joint():
    np.testing.assert_array_equal(ConstantDisturbance(2.0, nv=3)(0.0), [2.0, 2.0, 2.0])
    d = disturbance_from_spec({"kind": "sine", "amplitude": 5.0, "frequency": 1.0}, nv=3)
    np.testing.assert_allclose(d(0.25), [5.0, 5.0, 5.0])


def test_callable_with_and_without_peak():
    d = CallableDisturbance(lambda t: [t, -t], nv=2, peak=[1.0, 1.0])
    np.testing.assert_array_equal(d(0.5), [0.5, -0.5])
    np.testing.assert_array_equal(d.peak(), [1.0, 1.0])
    assert CallableDisturbance(lambda t: [0.0, 0.0], nv=2).peak() is None


def test_callable_checks_its_output():
    with pytest.raises(InvalidInput, match="nv = 2"):
        CallableDisturbance(lambda t: [1.0, 2.0, 3.0], nv=2)(0.0)
    with pytest.raises(InvalidInput, match="non-finite"):
        CallableDisturbance(lambda t: [math.nan, 0.0], nv=2)(0.0)
    with pytest.raises(InvalidInput, match="callable"):
        CallableDisturbance(42, nv=2)
    with pytest.raises(InvalidInput, match="peak"):
        CallableDisturbance(lambda t: [0.0], nv=1, peak=[-1.0])


@pytest.mark.parametrize("spec", [
    {"kind": "none"},
    {"kind": "constant", "value": [1.0, -2.0]},
    {"kind": "sine", "amplitude": [10.0, 10.0], "frequency": 0.5},
    {"kind": "sine", "amplitude": [1.0, 2.0], "frequency": [0.5, 2.0], "phase": [0.1, 0.2]},
])
def test_spec_round_trip(spec):
    d = disturbance_from_spec(spec, nv=2)
    assert d.spec() == spec
    again = disturbance_from_spec(d.spec(), nv=2)
    for t in (0.0, 0.3, 1.7):
        np.testing.assert_array_equal(again(t), d(t))


def test_none_spec_and_none_table():
    assert isinstance(disturbance_from_spec(None, nv=3), NoDisturbance)
    assert disturbance_from_spec({"kind": "none"}, nv=3).nv == 3


def test_unknown_kind_lists_the_kinds():
    with pytest.raises(ScenarioError) as err:
        disturbance_from_spec({"kind": "square", "amplitude": [1.0]}, nv=1)
    for kind in ("'constant'", "'none'", "'sine'", "'square'"):
        assert kind in str(err.value)


def test_wrong_amplitude_length_states_nv():
    with pytest.raises(ScenarioError, match="nv = 7"):
        disturbance_from_spec({"kind": "sine", "amplitude": [10.0, 10.0], "frequency": 0.5},
                              nv=7)
    with pytest.raises(ScenarioError, match="nv = 3"):
        disturbance_from_spec({"kind": "constant", "value": [1.0, 2.0]}, nv=3)


def test_spec_key_errors():
    with pytest.raises(ScenarioError, match=r"unknown key 'freq'.*'frequency'"):
        disturbance_from_spec({"kind": "sine", "amplitude": [1.0], "freq": 1.0}, nv=1)
    with pytest.raises(ScenarioError, match="missing key 'frequency'"):
        disturbance_from_spec({"kind": "sine", "amplitude": [1.0]}, nv=1)
    with pytest.raises(ScenarioError, match="missing key 'value'"):
        disturbance_from_spec({"kind": "constant"}, nv=1)
    with pytest.raises(ScenarioError, match="table"):
        disturbance_from_spec(["sine"], nv=1)


def test_bad_values_are_library_errors():
    with pytest.raises(InvalidInput, match="frequency"):
        SineDisturbance([1.0], frequency=-1.0)
    with pytest.raises(InvalidInput, match="finite"):
        ConstantDisturbance([math.inf])
    with pytest.raises(InvalidInput, match="numbers"):
        ConstantDisturbance(["a", "b"])
    with pytest.raises(InvalidInput, match="nv"):
        NoDisturbance(0)
    with pytest.raises(ScenarioError, match="phase"):
        disturbance_from_spec({"kind": "sine", "amplitude": [1.0, 1.0], "frequency": 1.0,
                               "phase": [0.0, 0.0, 0.0]}, nv=2)
    assert issubclass(ScenarioError, VscForceError)


def test_callable_has_no_scenario_table():
    with pytest.raises(ScenarioError, match="callable"):
        CallableDisturbance(lambda t: [0.0], nv=1).spec()
