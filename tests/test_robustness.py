"""Robustness: bad and good configurations (property-based), runtime faults, atomic saves, long and
large runs.

The fixed bad-value cases of tests/test_config.py are not repeated here: hypothesis draws the field,
the kind of fault and the value, and each property is checked on both validators, the Python
configuration and the C++ core's own (``_core.validate_config``).  Ctrl-C is covered by
tests/test_core.py.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
import textwrap
import time
import warnings

import numpy as np
import pytest
pytest.importorskip("hypothesis")  # in the test extra; the battery needs it

from hypothesis import HealthCheck, assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import flexarm
from flexarm import _core, reference
from flexarm.config import (CONTROLLER_KINDS, INTEGRATORS, MAX_CELLS, MIN_CELLS, PROFILES, SECTIONS, TIP_MOMENTS,
                            Choice, Config, ConfigError, GainConditionWarning, Real, RealVector,
                            TimeConfig, paper_config)

#: Modest, deterministic, no example database written into the repository.
PROPERTY = settings(max_examples=60, deadline=None, database=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])

#: The fields with independent constraints. The sampled-data section "control" has cross-field rules
#: (noise and backward differences need a control period; limits may be +inf): tests/test_sampled.py.
FIELDS = [(section, f.name, f.metadata["constraint"])
          for section, cls in SECTIONS.items() if section != "control" for f in dataclasses.fields(cls)]
REAL_FIELDS = [(s, n, c) for s, n, c in FIELDS if isinstance(c, Real)]
VECTOR_FIELDS = [(s, n, c) for s, n, c in FIELDS if isinstance(c, RealVector)]
CHOICE_FIELDS = [(s, n, c) for s, n, c in FIELDS if isinstance(c, Choice)]
ALL_KEYS = {f"{s}.{n}" for s, n, _ in FIELDS}

WRONG_TYPES = st.sampled_from(["0.5", "", None, True, False, b"1", 1 + 2j, [1.0], (1.0, 2.0), {"x": 1.0},
                               object()])
NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])


def _finite(**kw):
    """Finite floats (no NaN, no infinities) within the given bounds."""
    return st.floats(allow_nan=False, allow_infinity=False, **kw)


def out_of_range(c: Real):
    """Finite values that violate a Real constraint (None if it has no bounds)."""
    options = []
    if c.lo is not None:
        options.append(_finite(max_value=c.lo).filter(lambda x: not c.contains(x)))
    if c.hi is not None:
        options.append(_finite(min_value=c.hi).filter(lambda x: not c.contains(x)))
    return st.one_of(options) if options else None


def expect_config_error(dotted, func, *args, **kwargs) -> str:
    """Call func; it must raise ConfigError whose .field and message name the dotted field."""
    with pytest.raises(ConfigError) as info:
        func(*args, **kwargs)
    message = str(info.value)
    assert message.startswith(f"{dotted} ") or f"'{dotted}'" in message, message
    assert info.value.field == dotted, (info.value.field, dotted)
    return message


def expect_core_error(d, dotted) -> str:
    """The C++ core's own validation rejects the mapping, naming the field."""
    with pytest.raises(ValueError) as info:
        _core.validate_config(d)
    assert dotted in str(info.value), str(info.value)
    return str(info.value)


def shown(value) -> str:
    """How a message shows the value (the configuration's rule: floats by repr)."""
    return repr(float(value)) if isinstance(value, float) else repr(value)[:40]


# =====================================================================================================
# bad configurations, property-based
# =====================================================================================================
@st.composite
def bad_real(draw):
    """(section, name, constraint, bad value, kind) for a scalar real field."""
    section, name, c = draw(st.sampled_from(REAL_FIELDS))
    kinds = ["type", "non-finite"] + (["range"] if out_of_range(c) is not None else [])
    kind = draw(st.sampled_from(kinds))
    strategy = {"type": WRONG_TYPES, "non-finite": NON_FINITE}.get(kind)
    value = draw(strategy if strategy is not None else out_of_range(c))
    return section, name, c, value, kind


@PROPERTY
@given(bad_real())
def test_every_real_field_rejects_bad_values_naming_field_range_and_value(case):
    """A drawn scalar field with a drawn wrong type, non-finite or out-of-range value is refused by
    the Python configuration (message: field, kind of fault, allowed range, value) and by the core."""
    section, name, c, value, kind = case
    dotted = f"{section}.{name}"
    message = expect_config_error(dotted, paper_config().replace, **{dotted: value})
    words = {"type": "has the wrong type", "non-finite": "is not finite", "range": "is out of range"}[kind]
    assert words in message, message
    assert c.describe(name) in message, message             # the allowed range, e.g. "0 < beta < 1"
    assert shown(value) in message, message                 # the value as given
    # the same through a mapping (the TOML path), and the C++ core's own validation
    assert expect_config_error(dotted, Config.from_dict, {section: {name: value}}) == message
    expect_core_error({section: {name: value}}, dotted)


def boundary_values(c: Real):
    """The first values outside a Real constraint's range, on each bounded side."""
    out = []
    if c.lo is not None:
        out.append(c.lo if c.lo_strict else math.nextafter(c.lo, -math.inf))
        out.append(c.lo - 1.0)
    if c.hi is not None:
        out.append(c.hi if c.hi_strict else math.nextafter(c.hi, math.inf))
        out.append(c.hi * 10.0)
    return out


@pytest.mark.parametrize("section, name, c", REAL_FIELDS, ids=[f"{s}.{n}" for s, n, _ in REAL_FIELDS])
def test_every_real_field_rejects_every_kind_of_bad_value(section, name, c):
    """The exhaustive companion of the property above: every scalar field, every kind of fault."""
    dotted = f"{section}.{name}"
    cases = [(v, "is not finite") for v in (math.nan, math.inf, -math.inf) if not (c.allow_inf and v == math.inf)]
    cases += [(v, "has the wrong type") for v in ("1.0", None, True, [1.0])]
    cases += [(v, "is out of range") for v in boundary_values(c)]
    for value, words in cases:
        message = expect_config_error(dotted, paper_config().replace, **{dotted: value})
        assert words in message and c.describe(name) in message and shown(value) in message, message
        expect_core_error({section: {name: value}}, dotted)
    if c.allow_inf:                                    # "no limit"
        assert getattr(getattr(paper_config().replace(**{dotted: math.inf}), section), name) == math.inf
    if c.lo is not None and not c.lo_strict:           # the closed bound itself is allowed
        assert getattr(getattr(paper_config().replace(**{dotted: c.lo}), section), name) == c.lo


def valid_real(c: Real, value) -> bool:
    """Whether a Real constraint accepts the value (a finite, in-range real number, not a bool)."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            and c.contains(float(value)))


@PROPERTY
@given(st.sampled_from(VECTOR_FIELDS), st.integers(0, 5),
       st.one_of(WRONG_TYPES.filter(lambda v: not isinstance(v, (list, tuple))), NON_FINITE,
                 _finite(min_value=-1e3, max_value=1e3)))
def test_vector_fields_name_the_bad_entry(field, index, value):
    """One bad entry of sigma or W0 is refused with its index, the entry's range and the value."""
    section, name, c = field
    assume(not valid_real(c.element, value))
    dotted = f"{section}.{name}"
    entries = list(getattr(paper_config().controller, name))
    entries[index] = value
    message = expect_config_error(f"{dotted}[{index}]", paper_config().replace, **{dotted: entries})
    assert c.element.describe(f"{name}[j]") in message and shown(value) in message, message
    expect_core_error({section: {name: entries}}, dotted)


@pytest.mark.parametrize("name", ["sigma", "W0"])
def test_core_rejects_bool_entries_of_vectors(name):
    """Python and the core both refuse True as a number (it is a bool)."""
    entries = list(getattr(paper_config().controller, name))
    entries[0] = True
    expect_core_error({"controller": {name: entries}}, f"controller.{name}")


@PROPERTY
@given(st.integers(1, 8), st.integers(0, 9), st.data())
def test_centers_shape_is_checked(K, columns, data):
    """centers must be K rows of exactly 6 numbers, K the neuron count of sigma and W0."""
    centers = [[0.5] * columns for _ in range(K)]
    rows_ok = columns == 6
    changes = {"controller.centers": centers, "controller.sigma": [2000.0] * K,
               "controller.W0": [0.05] * K}
    if rows_ok:
        cfg = paper_config().replace(**changes)
        assert cfg.K == K and cfg.controller.centers == tuple((0.5,) * 6 for _ in range(K))
        assert _core.validate_config(cfg.to_dict())["controller"]["centers"] == [[0.5] * 6] * K
        other = data.draw(st.integers(1, 8).filter(lambda k: k != K))
        message = expect_config_error("controller.W0", paper_config().replace,
                                      **{**changes, "controller.W0": [0.05] * other})
        assert str(other) in message and str(K) in message
    else:
        message = expect_config_error("controller.centers[0]", paper_config().replace, **changes)
        assert f"has {columns} entries" in message and "exactly 6" in message
        expect_core_error({"controller": {k.split(".")[1]: v for k, v in changes.items()}},
                          "controller.centers")


@PROPERTY
@given(st.sampled_from(CHOICE_FIELDS), st.one_of(st.text(max_size=12), WRONG_TYPES))
def test_choice_fields_accept_only_their_options(field, value):
    """kind, integrator, tip_moment: any other string or type is refused with the options listed."""
    section, name, c = field
    dotted = f"{section}.{name}"
    if isinstance(value, str) and value in c.options:
        assert getattr(getattr(paper_config().replace(**{dotted: value}), section), name) == value
        return
    message = expect_config_error(dotted, paper_config().replace, **{dotted: value})
    assert c.describe(name) in message                      # "one of 'rbf', 'boundary', ..."
    if isinstance(value, str):
        assert "is not a valid choice" in message and repr(value) in message
        if value.lower() in c.options:                      # wrong case: the suggestion is exact
            assert f"did you mean {value.lower()!r}?" in message
    else:
        assert "wrong type" in message
    expect_core_error({section: {name: value}}, dotted)


def test_choice_options_are_the_documented_ones():
    """The choice fields are exactly those of docs/model.md §3, §4 and §6, plus the plant, the reference
    profile, what the adaptive law adapts and the disturbances' time courses."""
    from flexarm.config import DISTURBANCE_KINDS
    from flexarm.config_sections import NEWTON_STOPS
    from flexarm.config import PLANT_KINDS

    assert {c.options for _, _, c in CHOICE_FIELDS} == {tuple(PLANT_KINDS), CONTROLLER_KINDS, INTEGRATORS, TIP_MOMENTS,
                                                         PROFILES, ("both", "payload"), DISTURBANCE_KINDS,
                                                         NEWTON_STOPS}


@PROPERTY
@given(_finite(min_value=0.05, max_value=3.0), _finite(min_value=0.05, max_value=3.0),
       st.floats(min_value=-5.0, max_value=-0.3))
def test_grid_is_accepted_exactly_when_both_links_get_4_to_5000_cells(L1, L2, log_dx):
    """N_i = floor(L_i/dx + 0.5) must lie in [4, 5000] on both links; both validators agree."""
    dx = 10.0 ** log_dx
    cells = [math.floor(L / dx + 0.5) for L in (L1, L2)]
    ok = all(MIN_CELLS <= n <= MAX_CELLS for n in cells)
    changes = {"plant.L1": L1, "plant.L2": L2, "grid.dx": dx}
    d = {"plant": {"L1": L1, "L2": L2}, "grid": {"dx": dx}}
    if ok:
        cfg = paper_config().replace(**changes)
        assert (cfg.N1, cfg.N2) == tuple(cells)
        assert cfg.h1 * cfg.N1 == pytest.approx(L1, rel=1e-14)
        _core.validate_config(d)
    else:
        message = expect_config_error("grid.dx", paper_config().replace, **changes)
        assert ("too coarse" if min(cells) < MIN_CELLS else "too fine") in message
        assert f"{MIN_CELLS} <= N_i <= {MAX_CELLS}" in message and repr(dx) in message
        expect_core_error(d, "grid.dx")


@PROPERTY
@given(st.floats(min_value=-6.0, max_value=-1.0), st.integers(1, 400), st.integers(1, 400),
       st.sampled_from([0.0, 0.0, 0.5, 1e-6, -1e-6]))
def test_time_fields_duration_and_record_interval(log_dt, n_record, n_duration, frac):
    """duration >= dt; record_every = n dt (relative tolerance 1e-9) for n >= 1, <= duration.

    record_every = (n + frac) dt: frac = 0 is a multiple, 0.5 or ±1e-6 (>= 2.5e-9 relative) is not.
    The C++ core agrees.
    """
    dt = 10.0 ** log_dt
    record_every = (n_record + frac) * dt
    duration = n_duration * dt * 0.999 if n_duration == 1 else n_duration * dt
    fields = {"dt": dt, "record_every": record_every, "duration": duration}
    d = {"time": fields}
    if duration < dt:
        message = expect_config_error("time.duration", TimeConfig, **fields)
        assert "duration >= dt" in message
        expect_core_error(d, "time.duration")
    elif frac != 0.0:
        message = expect_config_error("time.record_every", TimeConfig, **fields)
        assert "is not a multiple of time.dt" in message and repr(record_every) in message
        expect_core_error(d, "time.record_every")
    elif record_every > duration:
        message = expect_config_error("time.record_every", TimeConfig, **fields)
        assert "record_every <= duration" in message
        expect_core_error(d, "time.record_every")
    else:
        t = TimeConfig(**fields)
        assert t.record_stride == n_record
        assert _core.validate_config(d)["time"]["dt"] == dt


def test_core_rejects_a_record_interval_longer_than_the_run():
    """Python and the core both refuse record_every > duration."""
    expect_core_error({"time": {"dt": 1e-3, "record_every": 0.5, "duration": 0.2}},
                      "time.record_every")


def _typo(key: str, data) -> str:
    """A one-character typo of a key: deletion, insertion, replacement or transposition."""
    i = data.draw(st.integers(0, len(key) - 1))
    letter = data.draw(st.sampled_from("abcdefghijklmnopqrstuvwxyz_0123456789"))
    kind = data.draw(st.sampled_from(["delete", "insert", "replace", "swap"]))
    if kind == "delete" and len(key) > 1:
        return key[:i] + key[i + 1:]
    if kind == "swap" and i + 1 < len(key):
        return key[:i] + key[i + 1] + key[i] + key[i + 2:]
    if kind == "replace":
        return key[:i] + letter + key[i + 1:]
    return key[:i] + letter + key[i:]


@PROPERTY
@given(st.sampled_from(sorted(ALL_KEYS)), st.data())
def test_unknown_toml_keys_are_rejected_with_a_suggestion(dotted, data):
    """A one-character typo of any key is refused, naming it, with the closest valid key (always
    for keys of 4+ characters) or the list of valid keys."""
    section, name = dotted.split(".")
    wrong = _typo(name, data)
    assume(wrong and wrong not in SECTIONS[section].field_names() and wrong.isidentifier())
    text = f"[{section}]\n{wrong} = 1.0\n"
    with pytest.raises(ConfigError) as info:
        Config.from_toml(text)
    message = str(info.value)
    assert f"'{section}.{wrong}'" in message and info.value.field == f"{section}.{wrong}"
    suggestion = re.search(r"did you mean '([^']+)'\?", message)
    if suggestion:
        assert suggestion.group(1) in ALL_KEYS, message
    else:
        assert "valid keys" in message and name in message
    if len(name) >= 4:                                      # a one-letter typo of a long key is found
        assert "did you mean" in message, message
    with pytest.raises(ValueError, match="unknown"):
        _core.validate_config({section: {wrong: 1.0}})


@st.composite
def good_config(draw):
    """A valid configuration: random subset of fields changed within their ranges."""
    changes = {}
    for section, name, c in REAL_FIELDS:
        if section == "time" or (section, name) == ("grid", "dx") or not draw(st.booleans()):
            continue
        lo = c.lo if c.lo is not None else -3.0
        hi = c.hi if c.hi is not None else lo + 10.0 ** draw(st.integers(-2, 3))
        if c.lo is not None and c.lo_strict:
            lo = c.lo + 1e-3 * (hi - c.lo)        # no denormal masses or inertias
        value = draw(_finite(min_value=lo, max_value=hi).filter(c.contains))
        if name in ("L1", "L2"):
            value = draw(_finite(min_value=0.3, max_value=2.0))
        changes[f"{section}.{name}"] = value
    for section, name, c in CHOICE_FIELDS:
        # "series" needs its points and "noise" its bandwidth (cross-field rules, tests/test_disturbance.py)
        options = [o for o in c.options if section != "disturbance" or o not in ("series", "noise")]
        if (section, name) == ("plant", "kind"):
            options = ["two_link"]      # these are the two-link arm's fields (the single link's: test_config)
        if (section, name) == ("controller", "kind"):
            options = [o for o in options if o != "linear"]  # it needs its [linear] section: test_linear_law
        changes[f"{section}.{name}"] = draw(st.sampled_from(options))
    K = draw(st.integers(1, 4))
    changes["controller.sigma"] = draw(st.lists(_finite(min_value=1e-3, max_value=1e4), min_size=K,
                                                max_size=K))
    changes["controller.W0"] = draw(st.lists(_finite(min_value=-10, max_value=10), min_size=K, max_size=K))
    changes["controller.centers"] = draw(st.lists(st.lists(_finite(min_value=-5, max_value=5),
                                                           min_size=6, max_size=6),
                                                  min_size=K, max_size=K))
    m2_min = changes.get("controller.m2_min", 0.58)
    if changes["controller.kind"] == "identifier" and not changes.get("controller.m2_max", 1.0) > m2_min:
        changes["controller.m2_max"] = 2.0 * m2_min            # the identifier's range of m̂2 is not empty
    L = min(changes.get("plant.L1", 0.6), changes.get("plant.L2", 0.8))
    changes["grid.dx"] = draw(_finite(min_value=L / 12, max_value=L / 4))
    dt = draw(st.sampled_from([1e-5, 1e-4, 5e-4]))
    n = draw(st.integers(1, 20))
    changes.update({"time.dt": dt, "time.record_every": n * dt, "time.duration": n * dt * 3})
    return changes


@PROPERTY
@given(good_config())
def test_good_configs_round_trip_and_the_core_accepts_them(changes):
    """Valid values are kept exactly (TOML, dict, repr) and both validators and the core accept them."""
    cfg = paper_config().replace(**changes)
    for dotted, value in changes.items():
        section, name = dotted.split(".")
        got = getattr(getattr(cfg, section), name)
        expected = (tuple(tuple(r) for r in value) if name == "centers"
                    else tuple(value) if isinstance(value, list) else value)
        assert got == expected, dotted
    assert Config.from_toml(cfg.to_toml()) == cfg
    assert Config.from_dict(cfg.to_dict()) == cfg
    core = _core.validate_config(cfg.to_dict())
    assert core == cfg.to_dict()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GainConditionWarning)   # (72) is a warning, not an error
        sim = flexarm.Simulator(cfg, check_stability=False)
    assert sim.n_state == cfg.n_state
    assert np.all(np.isfinite(sim.rhs(sim.state)))


# =====================================================================================================
# runtime faults
# =====================================================================================================
NOMINAL_LIMIT = 4.2930e-4     # s (docs/model.md §6), checked in tests/test_core.py and tests/test_physics.py
COMPARISON_LIMIT = 1.4422e-4

FAULTS = {
    # explicit above its limit, the check explicitly overridden
    "explicit-1.1x-nominal": ({"time.dt": 1.1 * NOMINAL_LIMIT}, paper_config),
    "explicit-1.1x-comparison": ({"time.dt": 1.1 * COMPARISON_LIMIT}, flexarm.comparison_config),
    "explicit-1.1x-rotary": ({"time.dt": 1.1 * NOMINAL_LIMIT, "plant.tip_moment": "rotary"}, paper_config),
    "explicit-1.1x-dx0.03": ({"time.dt": 1.1 * 9.848e-5, "grid.dx": 0.03}, paper_config),
    # absurd gains (below the explicit scheme's nominal limit, so the gains are what breaks it)
    "explicit-k1": ({"time.dt": 4e-4, "controller.k1": 1e9}, paper_config),
    "explicit-k5": ({"time.dt": 4e-4, "controller.k5": 1e9}, paper_config),
    "explicit-alpha": ({"time.dt": 4e-4, "controller.alpha": 1e9}, paper_config),
    # the implicit rule: a negative mass estimate (anti-damping) and gains beyond any Newton step
    "trapezoidal-negative-W0": ({"time.integrator": "trapezoidal", "controller.W0": [-1e3] * 6},
                                paper_config),
    "trapezoidal-k1-k3": ({"time.integrator": "trapezoidal", "controller.k1": 1e12,
                           "controller.k3": 1e12}, paper_config),
}


@pytest.mark.parametrize("name", sorted(FAULTS))
def test_unstable_runs_end_with_a_numerical_instability_error(name):
    """Never a hang, never a NaN-filled result: the error carries time, step, component, value and the
    rows recorded before the failure (every step is recorded here, so the count is exact)."""
    changes, factory = FAULTS[name]
    changes = {"time.integrator": "explicit", "time.duration": 2.0, **changes}
    changes["time.record_every"] = changes.get("time.dt", 5e-4)
    cfg = factory().replace(**changes)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GainConditionWarning)
        sim = flexarm.Simulator(cfg, check_stability=False)
    start = time.perf_counter()
    with pytest.raises(flexarm.NumericalInstabilityError) as info:
        sim.run()
    assert time.perf_counter() - start < 10.0
    err, dt = info.value, cfg.time.dt
    names = reference.component_names(reference.build_model(cfg)) + ["newton"]
    assert err.component in names
    assert (err.component if err.component != "newton" else "Newton iteration") in str(err)
    assert isinstance(err.step, int) and 0 <= err.step < 2.0 / dt
    assert err.time == pytest.approx(err.step * dt, rel=1e-9, abs=1e-15)
    assert f"step {err.step}" in str(err) and "t = " in str(err)
    if err.component != "newton":
        assert not abs(err.value) <= 1e6                   # non-finite or exploded
        assert err.step >= 1
    partial = err.partial_results
    assert isinstance(partial, flexarm.Results)
    rows = err.step if err.component != "newton" else err.step + 1   # the failed state is not recorded
    assert len(partial) == rows, (len(partial), err.step)
    for key, array in partial.arrays().items():
        assert np.all(np.isfinite(array)), key
    assert partial.t[-1] <= err.time + 1e-15


@pytest.mark.parametrize("integrator", ["explicit", "trapezoidal"])
def test_an_injected_non_finite_state_is_caught_before_stepping(integrator):
    """A NaN written into the state is reported as itself (not as a solver failure) before any step."""
    cfg = paper_config().replace(**{"time.integrator": integrator, "time.dt": 4e-4,
                                    "time.record_every": 4e-3})
    sim = flexarm.Simulator(cfg)
    y = sim.state.copy()
    y[sim.layout["u2"].start + 4] = math.nan
    sim.set_state(y)
    with pytest.raises(flexarm.NumericalInstabilityError) as info:
        sim.step(5)
    assert info.value.step == 0 and info.value.component == "u2[5]"
    assert math.isnan(info.value.value)
    with pytest.raises(flexarm.NumericalInstabilityError) as info:
        sim.run(0.01)
    assert info.value.component == "u2[5]" and len(info.value.partial_results) == 0


# =====================================================================================================
# atomic save
# =====================================================================================================
@pytest.fixture(scope="module")
def small_results():
    """A short nominal run (11 records) to save."""
    return flexarm.Simulator(paper_config().replace(**{"time.duration": 0.05})).run()


def _half_write_then(exc):
    """A stand-in for numpy.savez_compressed that writes part of a file, then fails."""
    real = np.savez_compressed

    def fake(file, *args, **kwargs):
        """Write the archive, cut it after 37 bytes, then fail."""
        real(file, *args, **kwargs)
        file.seek(0)
        file.truncate(37)               # a zip header without its directory
        raise exc

    return fake


@pytest.mark.parametrize("exc", [OSError(28, "No space left on device"), KeyboardInterrupt()],
                         ids=["disk-full", "ctrl-c"])
@pytest.mark.parametrize("existing", [False, True], ids=["new", "overwrite"])
def test_an_interrupted_save_leaves_no_half_written_file(small_results, tmp_path, monkeypatch,
                                                         exc, existing):
    """A save that fails midway (disk full, Ctrl-C) leaves neither a partial file nor a temporary
    one, and an existing file of the same name keeps its old, loadable content."""
    path = tmp_path / "run.npz"
    if existing:
        small_results.save(path)
        before = path.read_bytes()
    listing = set(os.listdir(tmp_path))
    monkeypatch.setattr(np, "savez_compressed", _half_write_then(exc))
    with pytest.raises(type(exc)):
        small_results.save(path)
    monkeypatch.undo()
    assert set(os.listdir(tmp_path)) == listing                # no stray temporary file
    if existing:
        assert path.read_bytes() == before                     # the old file is untouched
        np.testing.assert_array_equal(flexarm.Results.load(path).theta, small_results.theta)
    else:
        assert not path.exists()


def test_a_failed_rename_leaves_no_temporary_file(small_results, tmp_path, monkeypatch):
    """If the final rename fails the temporary file is removed; a later save works."""
    def fail(src, dst):
        """A rename refused by the file system."""
        raise PermissionError(13, "Permission denied", dst)

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(PermissionError):
        small_results.save(tmp_path / "run.npz")
    monkeypatch.undo()
    assert os.listdir(tmp_path) == []
    written = small_results.save(tmp_path / "run")            # and a normal save still works
    assert written.endswith("run.npz") and os.listdir(tmp_path) == ["run.npz"]


_KILLED_SAVE = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    import flexarm
    res = flexarm.Simulator(flexarm.paper_config().replace(**{"time.duration": 0.05})).run()
    def killed(file, *args, **kwargs):
        file.write(b"PK half an archive")
        file.flush()
        os.kill(os.getpid(), signal.SIGKILL)
    np.savez_compressed = killed
    res.save(sys.argv[1])
""")


def test_a_save_killed_with_sigkill_leaves_a_part_that_the_next_save_removes(small_results, tmp_path):
    """kill -9 in the middle of a save: the target keeps its old content; the temporary part it left
    is removed by the next save into that directory (its process is gone), while a part of a live
    process (one being written) is kept."""
    path = tmp_path / "run.npz"
    small_results.save(path)
    before = path.read_bytes()
    seen = []
    for _ in range(3):  # each killed save leaves its part and removes the one before
        proc = subprocess.run([sys.executable, "-c", _KILLED_SAVE, str(path)], capture_output=True)
        assert proc.returncode == -9
        parts = sorted(p.name for p in tmp_path.iterdir() if p.name.endswith(".npz.part"))
        assert len(parts) == 1 and parts[0] not in seen and path.read_bytes() == before
        seen.append(parts[0])
    live = tmp_path / parts[0].replace(parts[0].split("-")[2], str(os.getppid()), 1)
    live.write_bytes(b"being written")
    small_results.save(tmp_path / "other.npz")
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(["run.npz", "other.npz", live.name]), left
    np.testing.assert_array_equal(flexarm.Results.load(path).theta, small_results.theta)


def _damaged(small_results, tmp_path, name, **changes):
    small_results.save(tmp_path / "good.npz")
    data = dict(np.load(tmp_path / "good.npz"))
    data.update(changes)
    np.savez(tmp_path / name, **data)
    return tmp_path / name


@pytest.mark.parametrize("changes, match", [
    ({"theta": np.zeros((3, 7))}, r"theta has shape \(3, 7\), expected \(\d+, 2\) for \d+ records"),
    ({"u1": np.zeros((2, 3))}, r"u1 has shape \(2, 3\), expected"),
    ({"t": np.array(["a", "b"])}, r"t has dtype <U1, expected numbers"),
    ({"diagnostics_json": np.array("[1,2]")}, r"diagnostics_json holds a list, expected a JSON object"),
    ({"diagnostics_json": np.array("{nope")}, r"diagnostics_json is not valid JSON"),
    ({"config_toml": np.array("[plant]\nmt = -1\n")}, r"config_toml: plant.mt = -1 is out of range"),
    ({"W": np.array([object()] * 2, dtype=object)}, r"holds Python objects \(pickled data\)"),
])
def test_a_damaged_results_file_gives_one_clear_error(small_results, tmp_path, changes, match):
    path = _damaged(small_results, tmp_path, "bad.npz", **changes)
    with pytest.raises(ValueError, match=match) as info:
        flexarm.Results.load(path)
    assert "bad.npz" in str(info.value)


def test_files_that_are_not_results_are_named_as_such(tmp_path):
    np.save(tmp_path / "a.npy", np.zeros(3))
    (tmp_path / "r.bin").write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ValueError, match=r"a.npy is not a flexarm results file: a single NumPy array \(.npy\)"):
        flexarm.Results.load(tmp_path / "a.npy")
    with pytest.raises(ValueError, match=r"r.bin is not a flexarm results file: not a .npz \(zip\) file"):
        flexarm.Results.load(tmp_path / "r.bin")


@pytest.mark.parametrize("text", ["a = " + "[" * 4000 + "]" * 4000 + "\n",
                                  "[plant]\nmt = " + "{x = " * 3000 + "1" + "}" * 3000 + "\n",
                                  "[" + ".".join(["a"] * 3000) + "]\nx = 1\n"],
                         ids=["arrays", "inline-tables", "dotted-tables"])
def test_deeply_nested_toml_is_refused_naming_the_file(tmp_path, text):
    from flexarm.sweeps import load_spec

    path = tmp_path / "deep.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=r"deep.toml: invalid TOML: arrays or tables nested"):
        flexarm.Config.load(path)
    with pytest.raises(ConfigError, match=r"deep.toml: invalid TOML: arrays or tables nested"):
        load_spec(path)
    proc = subprocess.run([sys.executable, "-m", "flexarm", "check", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "deep.toml" in proc.stderr


# =====================================================================================================
# long and large runs: bounded memory with decimated recording
# =====================================================================================================
_MEASURE = textwrap.dedent("""
    import json, resource, sys, time
    import numpy as np
    import flexarm
    from flexarm.config import paper_config
    def status_mb(key):
        with open("/proc/self/status") as fh:
            line = next(l for l in fh if l.startswith(key + ":"))
        return int(line.split()[1]) / 1024.0                     # kB
    cfg = paper_config().replace(**json.loads(sys.argv[1]))
    sim = flexarm.Simulator(cfg)
    with open("/proc/self/clear_refs", "w") as fh:                 # reset the peak (VmHWM) to now
        fh.write("5")
    before = status_mb("VmRSS")
    start = time.perf_counter()
    res = sim.run()
    wall = time.perf_counter() - start
    print("MEASURED " + json.dumps({
        "wall": wall, "rss_growth_mb": status_mb("VmHWM") - before,
        "resident_growth_mb": status_mb("VmRSS") - before, "rows": len(res),
        "results_mb": sum(a.nbytes for a in res.arrays().values()) / 2**20,
        "theta_end": res.theta[-1].tolist(), "tip_end": res.tip[-1].tolist(),
        "finite": bool(all(np.all(np.isfinite(a)) for a in res.arrays().values())),
        "N": [cfg.N1, cfg.N2], "steps": sim.steps}))
""")


def _measure(changes):
    """Run a configuration in a fresh interpreter and measure its memory (Linux /proc).

    The peak resident set (VmHWM) is reset just before the run (``/proc/self/clear_refs``, "5"), so
    ``rss_growth_mb`` = VmHWM after the run - VmRSS before it is the most extra memory the run held
    at any moment; ``resident_growth_mb`` is what it still holds at the end (the records).
    """
    if not os.path.exists("/proc/self/clear_refs"):
        pytest.skip("needs Linux /proc/self/clear_refs to measure the peak resident set of a run")
    out = subprocess.run([sys.executable, "-c", _MEASURE, json.dumps(changes)], capture_output=True,
                         text=True, timeout=120, check=True)
    line = next(l for l in out.stdout.splitlines() if l.startswith("MEASURED "))
    return json.loads(line[len("MEASURED "):])


@pytest.mark.slow
def test_a_600_s_run_completes_with_bounded_memory():
    """600 s, trapezoidal, dt = 5e-4 (1.2 million steps), recorded every 1 s: 601 rows.

    Measured: 16-25 s wall (hence ``slow``), peak resident growth during the run 0.2-0.3 MB, of which
    the records are 0.22 MB.  Recording every step would need 1.2e6 rows x 456 bytes = 547 MB, and
    any per-step growth (a history, a leak of a few bytes per step) would exceed the bound.
    """
    m = _measure({"time.duration": 600.0, "time.record_every": 1.0})
    assert m["rows"] == 601 and m["steps"] == 1_200_000 and m["finite"]
    assert m["rss_growth_mb"] < 4.0, m
    assert m["results_mb"] < 0.3, m
    np.testing.assert_allclose(m["theta_end"], [0.5, 1.0], atol=1e-9)
    np.testing.assert_allclose(m["tip_end"], [0.0, 0.0], atol=1e-9)


def test_a_fine_grid_run_completes_with_bounded_memory():
    """dx = 0.006 (N1 = 100, N2 = 133, 478 states), trapezoidal, dt = 5e-4, 1 s, recorded every 10 ms.

    Measured: 0.2-0.4 s wall for 2000 steps, peak resident growth 0.22 MB = the records (0.20 MB): the
    Newton matrix is banded/sparse (docs/model.md §6) and allocated before the run.  θ(1 s) agrees with
    dx = 0.015 to 4e-7 rad.  The meter itself is checked on a run that must use memory: 15 s recorded
    at every step holds 30001 rows (11.2 MB), and the measured growth is that, 11.3 MB.
    """
    m = _measure({"grid.dx": 0.006, "time.duration": 1.0, "time.record_every": 0.01})
    assert m["N"] == [100, 133] and m["rows"] == 101 and m["finite"]
    assert m["rss_growth_mb"] < 4.0, m
    assert m["wall"] < 20.0, m
    coarse = flexarm.Simulator(paper_config().replace(**{"grid.dx": 0.015, "time.duration": 1.0})).run()
    np.testing.assert_allclose(m["theta_end"], coarse.theta[-1], atol=1e-6)
    control = _measure({"time.duration": 15.0, "time.record_every": 5e-4})
    assert control["rows"] == 30001
    assert control["rss_growth_mb"] == pytest.approx(control["results_mb"], abs=2.0), control
    assert control["rss_growth_mb"] > 10.0, control


# ------------------------------------------------------------------ defects closed with the control stage
def test_a_seed_beyond_int64_is_refused_with_its_range():
    with pytest.raises(flexarm.ConfigError, match=r"control.seed = 9223372036854775808 is out of range.*"
                                                  r"0 <= seed <= 9223372036854775807"):
        paper_config().replace(**{"control.seed": 2 ** 63})
    assert paper_config().replace(**{"control.seed": 2 ** 63 - 1}).control.seed == 2 ** 63 - 1


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_set_state_with_a_non_finite_time_is_refused_and_changes_nothing(bad):
    sim = flexarm.Simulator(paper_config())
    y = sim.state.copy()
    y[0] = 0.3
    with pytest.raises(ValueError, match=r"time = (nan|inf) is out of range: expected a finite number"):
        sim.set_state(y, time=bad)
    assert sim.time == 0.0 and sim.state[0] == 0.0


def test_summarize_of_no_records_says_so():
    from flexarm.summary import summarize

    sim = flexarm.Simulator(paper_config())
    sim.step(1)
    empty = sim.run(0.0)
    assert len(empty) == 0
    with pytest.raises(ValueError, match="hold no records"):
        summarize(empty)


def test_a_python_law_gets_read_only_arrays():
    from flexarm.controllers import Controller

    kept = []

    class Keeper(Controller):
        state_size = 1

        def compute(self, m, x):
            kept.append((m.values, x))
            return (0.0, 0.0, 0.0, 0.0), 0.0, np.zeros(1)

    sim = flexarm.Simulator(paper_config().replace(**{"controller.kind": "none"}), controller=Keeper())
    sim.step(1)
    values, x = kept[-1]
    with pytest.raises(ValueError, match="read-only"):
        values[0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        x[0] = 1.0


@pytest.mark.parametrize("size, error, match", [
    ("2", TypeError, r"controller.state_size = '2' has the wrong type: expected an int >= 0"),
    (2.0, TypeError, r"controller.state_size = 2.0 has the wrong type"),
    (True, TypeError, r"controller.state_size = True has the wrong type"),
    (-1, ValueError, r"controller.state_size = -1 is out of range: expected 0 to 1000"),
    (2 ** 40, ValueError, r"controller.state_size = 1099511627776 is out of range"),
])
def test_bad_python_state_sizes_are_refused(size, error, match):
    from flexarm.controllers import Controller

    class Sized(Controller):
        state_size = size

        def compute(self, m, x):
            return (0.0, 0.0, 0.0, 0.0), 0.0, None

    with pytest.raises(error, match=match):
        flexarm.Simulator(paper_config(), controller=Sized())


def test_a_rate_of_the_wrong_shape_is_refused():
    from flexarm.controllers import Controller

    class Column(Controller):
        state_size = 2

        def compute(self, m, x):
            return (0.0, 0.0, 0.0, 0.0), 0.0, np.zeros((2, 1))

    sim = flexarm.Simulator(paper_config(), controller=Column())
    with pytest.raises(ValueError, match=r"(?s)controller state rate dx = .* is not valid: expected a 1-d array"):
        sim.step(1)


# ------------------------------------------------------------------ step counts, record memory, overflow
@pytest.mark.parametrize("changes, field, match", [
    ({"time.dt": 1e-300}, "time.duration", r"time.duration = 15.0 is out of range \(1.5e\+301 steps\): expected "
                                           r"at most 1e\+11 steps of time.dt = 1e-300 s"),
    ({"time.duration": 1e20}, "time.duration", r"\(2e\+23 steps\): expected at most 1e\+11 steps"),
    ({"time.record_every": 5e-4, "time.duration": 1e5}, "time.memory_limit",
     r"this run would take 91.2001 GB: records 91.2 GB \(2e\+08 records of 456 bytes\) and workspace "
     r"4.9764e-05 GB \(58 states, trapezoidal\), above time.memory_limit = 4 GB"),
    ({"plant.L1": 1e308}, "grid.dx", r"grid.dx = 0.06 is too fine: link 1 \(L1 = 1e\+308 m\)"),
    ({"time.record_every": 1e308}, "time.record_every", r"time.record_every = 1e\+308 is out of range"),
    ({"control.period": 1e308}, "control.period", r"control.period = 1e\+308 is out of range"),
])
def test_runs_too_long_or_too_large_are_refused_at_validation(changes, field, match):
    with pytest.raises(flexarm.ConfigError, match=match) as info:
        paper_config().replace(**changes)
    assert info.value.field == field
    core = {}
    for dotted, value in changes.items():
        section, name = dotted.split(".")
        core.setdefault(section, {})[name] = value
    with pytest.raises(ValueError):                            # the core refuses them too
        _core.validate_config(core)


def test_the_workspace_of_a_fine_grid_counts_against_the_memory_limit():
    """The trapezoidal rule's set-up probes the sparsity of dF/dy in an n x n byte table: at dx = 3e-4
    (9 346 states) about 95 MB, which a 50 MB limit refuses; the explicit scheme needs 8 MB."""
    fine = {"grid.dx": 3e-4, "time.duration": 5e-3, "time.record_every": 5e-3, "time.memory_limit": 5e7}
    with pytest.raises(flexarm.ConfigError, match=r"workspace 0.0948245 GB \(9346 states, trapezoidal\)"):
        paper_config().replace(**fine)
    explicit = paper_config().replace(**dict(fine, **{"time.integrator": "explicit", "time.dt": 1e-7,
                                                       "time.record_every": 5e-3}))
    assert "workspace about 7.9768 MB" in flexarm.describe(explicit)


def test_the_memory_limit_can_be_raised_and_run_checks_its_own_duration():
    cfg = paper_config().replace(**{"time.record_every": 5e-4, "time.duration": 1e5, "time.memory_limit": 1e11})
    assert cfg.time.memory_limit == 1e11
    sim = flexarm.Simulator(paper_config())
    with pytest.raises(ValueError, match=r"duration = 1e\+18 s is out of range: expected at most 1e\+11 steps"):
        sim.run(1e18)
    with pytest.raises(ValueError, match=r"the records of this run would take 912 GB"):
        sim.run(1e7)
    assert sim.steps == 0                                      # nothing ran, nothing was allocated


def _deep(depth: int):
    x: object = 1.0
    for _ in range(depth):
        x = [x]
    return x


@pytest.mark.parametrize("call", ["replace", "from_dict", "replace-linear", "sweep"])
def test_python_values_nested_thousands_deep_get_a_config_error(call):
    """Not a RecursionError, wherever a value nested 3000 deep enters (showing it in the message or
    writing the sweep's record of its grid)."""
    from flexarm.sweeps import SpecError

    x = _deep(3000)
    with pytest.raises(ConfigError, match="nested") as err:
        if call == "replace":
            paper_config().replace(**{"controller.sigma": x})
        elif call == "from_dict":
            flexarm.Config.from_dict({"plant": {"mt": x}})
        elif call == "replace-linear":
            paper_config().replace(**{"linear.A": x})
        else:
            flexarm.sweep(paper_config(), grid={"plant.mt": [x]})
    assert call != "sweep" or isinstance(err.value, SpecError)


def test_a_file_that_sets_dt_alone_is_told_that_dt_is_what_it_set(tmp_path):
    with pytest.raises(ConfigError, match=r"time.record_every = 0.005 is not a multiple of time.dt = 0.05 s.*"
                                          r"this configuration sets time.dt; time.record_every keeps its default"):
        flexarm.Config.from_toml("[time]\ndt = 0.05\n")
    path = tmp_path / "dt.toml"
    path.write_text("[time]\ndt = 0.05\n", encoding="utf-8")
    for command in ("check", "run"):
        proc = subprocess.run([sys.executable, "-m", "flexarm", command, str(path), *(["--out", str(tmp_path)]
                               if command == "run" else [])], capture_output=True, text=True)
        assert proc.returncode == 2 and "this configuration sets time.dt" in proc.stderr, proc.stderr
