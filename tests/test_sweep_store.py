"""The sweep store: what it is made of (its identity, a law of your own included), its lock (no step that
discards a store runs while a live sweep holds it), what it reads back (every cell checked against its
column) and the directories it refuses or reads read-only."""
import errno
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import flexarm
import flexarm.studies.sweep_store as sweep_store
from flexarm.config import paper_config
from flexarm.controllers import Controller
from flexarm.sweeps import SpecError, SweepStore, SweepStoreWarning, law_identity, load_spec

#: Tiny runs: 50 ms on a coarse grid.
BASE = paper_config().replace(**{"time.duration": 0.05, "grid.dx": 0.15})
GRID = {"plant.mt": [1.5, 2.0]}
METRICS = ["final_a", "steps", "backend"]


def run(store=None, **kwargs):
    args = dict(base_config=BASE, grid=GRID, metrics=METRICS, workers=1)
    args.update(kwargs)
    return flexarm.sweep(**args, store=store)


def snapshot(directory):
    """Every file of a directory (but the lock file) and its bytes."""
    return {name: (directory / name).read_bytes() for name in sorted(os.listdir(directory))
            if name != ".lock" and (directory / name).is_file()}


# ------------------------------------------------------------------------------------- laws

class Zero(Controller):
    """A law of your own that does nothing, with a gain k (its identity: its public attributes)."""

    def __init__(self, k=1.0):
        self.k = k
        self._calls = 0     # private: not a part of its identity

    def compute(self, m, x):
        self._calls += 1
        return (0.0, 0.0, 0.0, 0.0), 0.0, None


class OtherZero(Zero):
    """The same attributes, another class."""


class WithParams(Zero):
    """A law whose ``params`` are its identity (not its other attributes)."""

    def __init__(self, params, note="ignored"):
        super().__init__()
        self.params, self.note = params, note


class WithHook(Zero):
    """A law that says what it is."""

    def __init__(self, version):
        super().__init__()
        self.version = version

    def sweep_identity(self):
        return {"version": self.version}


class Slotted(Controller):
    """A law with __slots__: its public slots are its identity."""

    __slots__ = ("gain", "_seen")

    def __init__(self, gain):
        self.gain, self._seen = gain, 0

    def compute(self, m, x):
        return (0.0, 0.0, 0.0, 0.0), 0.0, None


def _compiled(params):
    pytest.importorskip("numba")
    return flexarm.controllers.CompiledController(_compiled_law, params=params)


def _compiled_law(m, x, p, u, dx):
    for k in range(5):
        u[k] = 0.0 * p[0]


def test_law_identity_forms():
    assert law_identity(Zero(1.0)) == "Zero(k=1.0)"        # the private counter is left out
    assert law_identity(Zero(np.float64(2))) == "Zero(k=2.0)"
    assert law_identity(OtherZero(1.0)) == "OtherZero(k=1.0)"
    assert law_identity(WithParams([1, 2.5], note="x")) == "WithParams(params=[1, 2.5])"
    assert law_identity(WithParams(np.array([1.0]))) == "WithParams(params=array([1.0]))"
    assert law_identity(WithHook(3)) == "WithHook({'version': 3})"
    assert law_identity(Slotted(2)) == "Slotted(gain=2)"
    law = Zero(object())                                       # no address: the same in every process
    assert law_identity(law) == "Zero(k=<object>)"
    assert law_identity(Zero(len)) == "Zero(k=<builtin_function_or_method len>)"
    law.k = law                                                # itself: a bounded form, no recursion
    assert law_identity(law).startswith("Zero(k=Zero(k=Zero(k=") and "..." in law_identity(law)
    if pytest.importorskip("numba"):
        assert law_identity(_compiled([3.0])) == ("CompiledController(_compiled_law, name='_compiled_law', "
                                                  "params=[3.0], state_size=0, initial_state=[], uses_oracle=False)")


@pytest.mark.parametrize("first, second, needles", [
    (lambda: Zero(1.0), lambda: Zero(2.0), ("made with controller Zero(k=1.0)", "this sweep uses Zero(k=2.0)")),
    (lambda: Zero(1.0), lambda: OtherZero(1.0), ("Zero(k=1.0)", "uses OtherZero(k=1.0)")),
    (lambda: WithParams([1.0]), lambda: WithParams([1.5]), ("WithParams(params=[1.0])", "WithParams(params=[1.5])")),
    (lambda: WithHook(1), lambda: WithHook(2), ("WithHook({'version': 1})", "WithHook({'version': 2})")),
    (lambda: _compiled([1.0]), lambda: _compiled([2.0]), ("params=[1.0]", "params=[2.0]")),
    (lambda: None, lambda: Zero(1.0), ("the built-in law (controller.kind)", "uses Zero(k=1.0)")),
    (lambda: Zero(1.0), lambda: None, ("made with controller Zero(k=1.0)", "uses the built-in law")),
    # a factory: one law per run, the second run's differs
    (lambda: (lambda cfg: Zero(1.0)), lambda: (lambda cfg: Zero(cfg.plant.mt)),
     ("made with controller Zero(k=1.0)", "2 laws, one per run: Zero(k=1.5); Zero(k=2.0)")),
    (lambda: (lambda cfg: Zero(cfg.plant.mt)), lambda: (lambda cfg: Zero(3.0 if cfg.plant.mt == 2.0 else 1.5)),
     ("Zero(k=1.5); Zero(k=2.0)", "Zero(k=1.5); Zero(k=3.0)")),
])
def test_a_resume_with_another_law_is_refused_naming_both(tmp_path, first, second, needles):
    store = tmp_path / "s"
    made = run(store, controller=first())
    before = snapshot(store)
    with pytest.raises(SpecError) as info:
        run(store, controller=second())
    message = str(info.value)
    assert f"store {store} holds another sweep" in message and "--restart" in message
    for needle in needles:
        assert needle in message, (needle, message)
    assert snapshot(store) == before                      # nothing appended, nothing mixed
    again = run(store, controller=first())                # the same law again: resumes, computes nothing
    assert again == made and again.meta["computed"] == 0


def test_the_same_law_in_new_objects_resumes(tmp_path):
    store = tmp_path / "s"
    first = run(store, controller=lambda cfg: Zero(1.0))
    shared = Zero(1.0)
    shared._calls = 12345                                 # what it did before: not its identity
    again = run(store, controller=shared)
    assert again == first and again.meta["computed"] == 0 and again.meta["resumed"] == 2
    assert json.loads((store / "manifest.json").read_text())["controller"] == "Zero(k=1.0)"


@pytest.mark.parametrize("change, needles", [
    ({"base_config": BASE.replace(**{"time.duration": 0.06})}, ("base configuration differs", "time.duration = 0.05 there, 0.06 here")),
    ({"base_config": BASE.replace(**{"grid.dx": 0.12})}, ("grid.dx = 0.15 there, 0.12 here",)),
    ({"grid": {"plant.mt": [1.5, 2.5]}}, ("its grid has plant.mt = [1.5, 2.0]; this sweep's has [1.5, 2.5]",)),
    ({"grid": {"plant.m2": [0.6, 0.7]}}, ("it varies plant.mt; this sweep varies plant.m2",)),
    ({"grid": {"plant.mt": ["1.5", "2.0"]}}, ('plant.mt = [1.5, 2.0]; this sweep\'s has ["1.5", "2.0"]',)),
    ({"metrics": ["final_a"]}, ("its metrics are final_a, steps, backend; this sweep's are final_a",)),
])
def test_a_resume_with_another_sweep_names_what_differs(tmp_path, change, needles):
    store = tmp_path / "s"
    run(store)
    before = snapshot(store)
    with pytest.raises(SpecError, match="holds another sweep") as info:
        run(store, **change)
    for needle in needles:
        assert needle in str(info.value), (needle, str(info.value))
    assert snapshot(store) == before


def test_a_store_of_the_built_in_law_keeps_its_identity(tmp_path):
    """The hash of a sweep with the built-in law is the one stores made before laws were recorded
    have: they resume; one made with a law of your own, unrecorded, is refused with --restart."""
    import hashlib

    store = tmp_path / "s"
    first = run(store)
    manifest = json.loads((store / "manifest.json").read_text())
    names, rows = ["plant.mt"], [(1.5,), (2.0,)]
    old = json.dumps({"base": BASE.to_toml(), "names": names,
                      "rows": [[type(v).__name__, repr(v)] for row in rows for v in row], "metrics": METRICS},
                     sort_keys=True)
    assert manifest["spec_hash"] == hashlib.sha256(old.encode("utf-8")).hexdigest()
    for key in ("controller", "controller_hash"):          # as the version before wrote it
        del manifest[key]
    (store / "manifest.json").write_text(json.dumps(manifest))
    again = run(store)
    assert again == first and again.meta["computed"] == 0
    with pytest.raises(SpecError, match=r"did not record a law of your own; this sweep uses Zero\(k=1.0\): "
                                        r"start it over \(--restart"):
        run(store, controller=Zero(1.0))


# ------------------------------------------------------------------------------------- the lock

_HOLDER = textwrap.dedent("""
    import os
    import sys
    import flexarm
    from flexarm.sweeps import load_spec

    state = {"held": False}

    def hold(fraction):  # a live sweep: once its first run is stored, it waits for a line on stdin
        with open(os.path.join(sys.argv[2], "rows.csv"), encoding="utf-8") as fh:
            stored = fh.read().count(chr(10)) - 1
        if stored >= 1 and not state["held"]:
            state["held"] = True
            print("holding", flush=True)
            sys.stdin.readline()

    table = flexarm.sweep(**load_spec(sys.argv[1]), store=sys.argv[2], workers=1, progress=hold)
    print(len(table), table.meta["computed"], ",".join(table["status"].tolist()), flush=True)
""")

SPEC = """\
metrics = ["final_a"]
[config]
"time.duration" = 0.05
"grid.dx" = 0.15
[grid]
"plant.mt" = [1.5, 2.0, 2.5]
"""


def _cli(*args):
    env = dict(os.environ, SKBUILD_EDITABLE_VERBOSE="0")
    env.pop("FLEXARM_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "flexarm", *map(str, args)], env=env, capture_output=True,
                          text=True, timeout=120)


def test_restart_never_discards_a_store_that_a_live_sweep_holds(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC, encoding="utf-8")
    out = tmp_path / "out"
    with subprocess.Popen([sys.executable, "-c", _HOLDER, str(spec), str(out)], stdin=subprocess.PIPE,
                          stdout=subprocess.PIPE, text=True) as holder:
        try:
            assert holder.stdout.readline().strip() == "holding"
            before = snapshot(out)
            assert set(before) == {"manifest.json", "rows.csv"} and before["rows.csv"].count(b"\n") == 2
            proc = _cli("sweep", spec, "--out", out, "--restart", "--quiet")
            assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
            assert "in use by another sweep (pid" in proc.stderr and str(out) in proc.stderr
            with pytest.raises(SpecError, match="in use by another sweep"):
                flexarm.sweep(**load_spec(spec), store=out, restart=True)
            with pytest.raises(SpecError, match="in use by another sweep"):
                SweepStore(out).discard()
            with pytest.raises(SpecError, match="in use by another sweep"):   # nor a plain resume
                flexarm.sweep(**load_spec(spec), store=out)
            assert snapshot(out) == before                     # every file in place, byte for byte
            holder.stdin.write("\n")
            holder.stdin.flush()
            assert holder.stdout.readline().split() == ["3", "3", "ok,ok,ok"]   # the live sweep lost nothing
            assert holder.wait(timeout=60) == 0
        finally:
            if holder.poll() is None:  # only when something above failed
                holder.kill()
    done = flexarm.sweep(**load_spec(spec), store=out)
    assert done.meta["computed"] == 0 and set(done["status"]) == {"ok"}
    # once no sweep holds it, --restart discards it (under the lock) and runs everything again
    proc = _cli("sweep", spec, "--out", out, "--restart", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "found in" not in proc.stdout and "3 runs (3 ok)" in proc.stdout


def test_the_lock_is_held_until_the_table_has_been_read(tmp_path, monkeypatch):
    store = tmp_path / "s"
    real = SweepStore.rows
    seen = []

    def rows(self, *args, **kwargs):
        with pytest.raises(SpecError, match="in use by another sweep"):   # another open file: refused
            SweepStore(store).discard()
        seen.append(len(args))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(SweepStore, "rows", rows)
    first = run(store)
    assert len(seen) == 2          # when it is opened, and the final read of the table
    monkeypatch.setattr(SweepStore, "rows", real)
    SweepStore(store).discard()    # free again: discarded
    assert snapshot(store) == {}
    assert run(store) == first


def test_discard_refuses_a_directory_that_is_not_a_store(tmp_path):
    (tmp_path / "manifest.json").write_text('{"mine": true}')
    (tmp_path / "rows.csv").write_text("my own data\n")
    with pytest.raises(SpecError, match="not a flexarm sweep manifest"):
        SweepStore(tmp_path).discard()
    with pytest.raises(SpecError, match="not a flexarm sweep manifest"):
        run(tmp_path, restart=True)
    assert (tmp_path / "rows.csv").read_text() == "my own data\n"
    with pytest.raises(TypeError, match="give store=DIR"):
        run(None, restart=True)


# ------------------------------------------------------------------------------------- damaged rows

def _damage_cell(column, value):
    def damage(lines, header):
        cells = lines[1].rstrip("\n").split(",")
        cells[header.index(column)] = value
        lines[1] = ",".join(cells) + "\n"
    return damage


def _truncate(lines, header):
    lines[1] = lines[1][:12] + "\n"


def _swallow(lines, header):          # an unbalanced quote: the reader would take the next lines into it
    lines[1] = lines[1].replace(",ok,", ',"ok,', 1)


@pytest.mark.parametrize("damage, needle", [
    (_damage_cell("final_a", "0.65\x0012"), "a NUL byte in final_a"),
    (_damage_cell("final_a", "abc"), "final_a = 'abc', expected a number"),
    (_damage_cell("final_a", ""), "final_a = '', expected a number"),
    (_damage_cell("steps", "1e"), "steps = '1e', expected a number"),
    (_damage_cell("final_a", "1_000"), "final_a = '1_000', expected a number"),   # float() takes these
    (_damage_cell("failure_time", " nan"), "failure_time = ' nan', expected a number"),
    (_damage_cell("plant.mt", "1.7"), "plant.mt = '1.7', expected run 0's '1.5'"),
    (_damage_cell("status", "okay"), "status = 'okay', expected one of ok, invalid"),
    (_damage_cell("unstable", "maybe"), "unstable = 'maybe', expected True or False"),
    (_damage_cell("unstable", "True"), "unstable = True with status = ok"),
    (_damage_cell("error", "caf\udce9"), "bytes that are not UTF-8 in error"),
    (_truncate, "cells, expected 9"),
    (_swallow, "line 2:"),
])
def test_a_damaged_row_is_reported_and_run_again(tmp_path, damage, needle):
    store = tmp_path / "s"
    first = run(store)
    path = store / "rows.csv"
    text = path.read_bytes().decode("utf-8")
    lines = text.splitlines(keepends=True)
    damage(lines, lines[0].rstrip("\n").split(","))
    path.write_bytes("".join(lines).encode("utf-8", errors="surrogateescape"))
    with pytest.warns(SweepStoreWarning, match="damaged line") as record:
        again = run(store)
    message = str(record[0].message)
    assert f"store {store}: rows.csv holds 1 damaged line (line 2: " in message and needle in message, message
    assert again == first and again.meta["computed"] == 1 and again.meta["damaged"] == 1
    # the store holds intact lines only now: no report, nothing to compute
    assert path.read_bytes().count(b"\n") == 3 and b"\x00" not in path.read_bytes()
    done = run(store)
    assert done == first and done.meta["computed"] == 0 and "damaged" not in done.meta


def test_a_damaged_later_line_is_not_replaced_by_an_earlier_one(tmp_path):
    """A run computed again has two lines; if the later one is damaged, the run is computed again
    (never the earlier line in its place: it may be the failure that was being replaced)."""
    store = tmp_path / "s"
    first = run(store)
    path = store / "rows.csv"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines) + lines[1].replace(",ok,", ",ok,x,", 1))
    with pytest.warns(SweepStoreWarning, match="line 4: 10 cells"):
        again = run(store)
    assert again == first and again.meta["computed"] == 1


def test_a_quoted_value_over_several_lines_is_intact(tmp_path):
    grid = {"controller.kind": ["rbf", "a\nb"]}         # the second is invalid: its row says why
    store = tmp_path / "s"
    first = run(store, grid=grid)
    assert first["status"].tolist() == ["ok", "invalid"]
    again = run(store, grid=grid)                       # no warning (the suite turns warnings into errors)
    assert again == first and again.meta["computed"] == 0


# ------------------------------------------------------------------------------------- failed writes

def _no_space(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_failed_write_leaves_no_temporary_file(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep_store.os, "fsync", _no_space)
    store = tmp_path / "s"
    with pytest.raises(SpecError, match=rf"store {store}: cannot write {store / 'manifest.json'} "
                                        r"\(No space left on device\): free some space"):
        run(store)
    assert os.listdir(store) == [".lock"]
    table = flexarm.SweepTable({"x": [1.0]})
    with pytest.raises(OSError, match="No space"):
        table.to_csv(tmp_path / "t.csv")
    assert sorted(os.listdir(tmp_path)) == ["s"]
    monkeypatch.undo()
    first = run(store)
    # a damaged store whose cleaned rows cannot be written: the store is left as it was
    path = store / "rows.csv"
    damaged = path.read_text().replace(",ok,", ",ok?,", 1)
    path.write_text(damaged)
    monkeypatch.setattr(sweep_store.os, "fsync", _no_space)
    with pytest.raises(SpecError, match=r"cannot write .*rows.csv \(No space left on device\)"):
        run(store)
    assert path.read_text() == damaged and sorted(os.listdir(store)) == [".lock", "manifest.json", "rows.csv"]
    monkeypatch.undo()
    with pytest.warns(SweepStoreWarning):
        assert run(store) == first


def test_the_temporary_files_of_a_killed_write_are_removed_under_the_lock(tmp_path):
    store = tmp_path / "s"
    first = run(store)
    for name in ("rows.csv.4242.1.part", "manifest.json.4242.1.part"):   # as a kill mid-write leaves them
        (store / name).write_text("half")
    (store / "notes.part").write_text("not the store's")
    assert run(store) == first
    assert sorted(os.listdir(store)) == [".lock", "manifest.json", "notes.part", "rows.csv"]


def test_a_failed_append_is_the_stores_error(tmp_path, monkeypatch):
    store = tmp_path / "s"
    real = open

    def full(path, mode="r", *args, **kwargs):
        if str(path).endswith("rows.csv") and "a" in mode:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, mode, *args, **kwargs)

    monkeypatch.setattr(sweep_store, "open", full, raising=False)
    with pytest.raises(SpecError, match=r"cannot append run \d to .*rows.csv \(No space left on device\)"):
        run(store)
    monkeypatch.undo()
    assert run(store).meta["computed"] == 2


# ------------------------------------------------------------------------------------- odd paths

@pytest.mark.parametrize("make, needle", [
    (lambda d: (d / "manifest.json").mkdir(), "manifest.json (it is a directory, expected a file)"),
    (lambda d: (d / "rows.csv").mkdir(), "rows.csv (it is a directory, expected a file)"),
    (lambda d: (d / ".lock").mkdir(), ".lock (it is a directory, expected a file)"),
])
def test_a_directory_where_a_file_goes_is_a_store_error(tmp_path, make, needle):
    store = tmp_path / "s"
    store.mkdir()
    make(store)
    with pytest.raises(SpecError, match=rf"store {store}") as info:
        run(store)
    assert needle in str(info.value), str(info.value)


def test_odd_store_paths_are_store_errors(tmp_path):
    (tmp_path / "link").symlink_to(tmp_path / "nowhere")
    with pytest.raises(SpecError, match=r"store = '.*link' is a symbolic link to '.*nowhere', which does not exist"):
        run(tmp_path / "link")
    (tmp_path / "file").write_text("x")
    with pytest.raises(SpecError, match=r"store = '.*file' is a file: expected a directory"):
        run(tmp_path / "file")
    with pytest.raises(SpecError, match=r"cannot create the directory .*file/s \(a part of the path is a file"):
        run(tmp_path / "file" / "s")
    (tmp_path / "file-link").symlink_to(tmp_path / "file")
    with pytest.raises(SpecError, match="is a file"):
        run(tmp_path / "file-link")


def _read_only(monkeypatch):
    """The store's directory as on read-only media: every open for writing fails (EROFS)."""
    real = open

    def ro(path, mode="r", *args, **kwargs):
        if any(c in mode for c in "wax+"):
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real(path, mode, *args, **kwargs)

    monkeypatch.setattr(sweep_store, "open", ro, raising=False)


@pytest.mark.parametrize("lock_file", [True, False])
def test_a_finished_store_reads_from_read_only_media(tmp_path, monkeypatch, lock_file):
    store, partial = tmp_path / "s", tmp_path / "partial"
    first = run(store)
    three = {"plant.mt": [1.5, 2.0, 2.5]}
    run(partial, grid=three)
    rows = (partial / "rows.csv").read_text().splitlines(keepends=True)
    (partial / "rows.csv").write_text("".join(rows[:3]))       # as a sweep interrupted after two runs
    if not lock_file:
        (store / ".lock").unlink()
        (partial / ".lock").unlink()
    before = snapshot(store), snapshot(partial)
    _read_only(monkeypatch)
    again = run(store)
    assert again == first and again.meta["computed"] == 0
    # what cannot be done there is refused, naming the store and why
    with pytest.raises(SpecError, match=rf"store {partial} is read-only \(Read-only file system\): it holds 2 of "
                                        r"the 3 runs, and the other 1 cannot be stored; make it writable"):
        run(partial, grid=three)
    with pytest.raises(SpecError, match=rf"store {store} is read-only \(Read-only file system\): cannot discard it"):
        run(store, restart=True)
    with pytest.raises(SpecError, match=rf"store {tmp_path / 'new'} is read-only \(Read-only file system\): "
                                        "cannot start a sweep in it"):
        run(tmp_path / "new")
    assert (snapshot(store), snapshot(partial)) == before


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="chmod does not stop root")
def test_a_store_in_a_read_only_directory(tmp_path):
    store = tmp_path / "s"
    first = run(store)
    os.chmod(store, 0o555)
    try:
        assert run(store) == first
        with pytest.raises(SpecError, match="is read-only"):
            run(store, restart=True)
    finally:
        os.chmod(store, 0o755)


# ------------------------------------------------------------------------------------- the spec file

def test_a_spec_that_fixes_a_field_its_grid_varies_is_refused(tmp_path):
    spec = tmp_path / "s.toml"
    for config, table in (('"plant.mt" = 2.0', '[grid]\n"plant.mt" = [1.5, 2.5]'),
                          ("[config.plant]\nmt = 2.0", '[grid.plant]\nmt = [1.5, 2.5]'),
                          ('"plant.mt" = 2.0', '[samples]\n"plant.mt" = ["uniform", 1.5, 2.5]\nn = 2')):
        head = config if config.startswith("[") else f"[config]\n{config}"
        text = f"{head}\n{table}\n" if "n = 2" not in table else f"n = 2\n{head}\n{table.replace(chr(10) + 'n = 2', '')}\n"
        spec.write_text(text, encoding="utf-8")
        with pytest.raises(SpecError, match=r"s.toml: \[config\] sets plant.mt = 2.0 and \[(grid|samples)\] varies it"):
            load_spec(spec)
    spec.write_text('[config]\n"plant.m2" = 0.6\n[grid]\n"plant.mt" = [1.5]\n', encoding="utf-8")
    assert load_spec(spec)["base_config"].plant.m2 == 0.6
