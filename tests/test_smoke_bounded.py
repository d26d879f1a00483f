"""Reaching's a3, a1 and a2 of the session's smoke study (``tests/smoke_study.py``)
made again over three bounded invocations, each on a machine of its own, from a copy
of its results. This file comes last in a test session (``tests/conftest.py``), with
``test_smoke_scale.py`` and ``test_smoke_replays.py``, by when the other worker is likely to have made the study."""
import json
import shutil
import time

from mbold.study.runner import Study


FACTOR = 3  # how far an estimate may be from what it estimates, either way (tests of bounded runs)
LATE = ("# %%\nimport pathlib as _pl, time as _t\nfrom mbold.core import context as _c\n"
        "_mark, _ensure = _pl.Path({mark!r}), _c.ensure_time\n"
        "def _late(needed, what):\n"
        "    if {trigger!r} in what and not _mark.exists():  # the time is spent here, on the first machine only\n"
        "        _mark.write_text(what)\n        _c.enter(deadline=_t.time() - 1)\n"
        "    _ensure(needed, what)\n"
        "_c.ensure_time = _late\n\n")


def _stopping_at(notebook, trigger: str, mark) -> None:
    """``notebook`` (a file) made to find its deadline passed at the first check whose
    words hold ``trigger``, once: as if the time of a bounded invocation were spent there."""
    text = notebook.read_text()
    cut = text.index("# %%", text.index('# %% tags=["parameters"]') + 5)
    notebook.write_text(text[:cut] + LATE.format(mark=str(mark), trigger=trigger) + text[cut:])


def _science(rec: dict) -> dict:
    """What a run computed: its record less the times and where and when it ran."""
    rec = json.loads(json.dumps(rec))
    for k in ("wall_seconds", "started", "finished", "seal", "machine", "commit", "code", "fingerprint", "inputs",
              "upstream", "resources", "goals_by_machine", "params_file"):
        rec.pop(k, None)
    drop = ("seconds", "machine", "fps", "ms_per", "trained_here")  # times, and which machine trained a model

    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items() if not any(d in k for d in drop)}
        return [clean(x) for x in v] if isinstance(v, list) else v
    return clean(rec)


def test_three_bounded_invocations_on_three_machines_end_with_the_records_of_one_unbroken_run(smoke, root, tmp_path,
                                                                                               monkeypatch):
    """a1 and a2 of reach (seed 0), gone from a copy of the smoke results with the
    models they kept, made again as three bounded invocations, each on a "machine" of
    its own (an empty cache, a fresh copy of the results the last one left): the
    first stops in a1's training (its checkpoint kept in the results), the second
    finishes a1 and stops a2 after two goals, the third finishes a2 from the results'
    models and goals. Their records are the unbroken smoke run's; nothing finished was
    computed twice. What the runner estimated before each invocation (from the records
    committed in the checkout, and what the last invocation kept) is within ``FACTOR`` of
    what was left then, in time and in bytes written to that machine's cache."""
    from mbold.study import scheduler
    from mbold.study.machine import label, machine

    study, records, out = smoke
    picked, results = (["a3_environments", "a1_distance", "a2_mpc"], ["reach"], [0]), tmp_path / "committed"
    shutil.copytree(out, results / "smoke")
    shutil.copytree(out / "records", root / "results" / "smoke" / "records")  # as committed in the checkout
    for notebook in ("a1_distance", "a2_mpc"):
        (results / "smoke" / "records" / f"{notebook}-reach-s0.json").unlink()
        for m in records[notebook, "reach"]["models"]:
            for gone in (results / "smoke" / m["path"], (results / "smoke" / m["path"]).with_suffix(".json")):
                gone.unlink(missing_ok=True)
    _stopping_at(root / "notebooks" / "a1_distance.py", "updates 5 to 6", tmp_path / "a1-stopped")
    _stopping_at(root / "notebooks" / "a2_mpc.py", "goal 2 of", tmp_path / "a2-stopped")
    left, got, said, took, wrote = [], {}, [], [], []
    for n in range(3):
        monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / f"cache-{n}"))
        fresh = tmp_path / f"machine-{n}"
        shutil.copytree(results, fresh)
        study = Study(root, results=fresh)
        t0 = time.time()
        got.update({r["notebook"]: r for r in study.run("smoke", *picked, progress=False, jobs=2, seconds=3600)})
        took.append(time.time() - t0)
        said.append(study.estimate)
        wrote.append(sum(f.stat().st_size for f in (tmp_path / f"cache-{n}").rglob("*") if f.is_file()))
        left.append([r.notebook for r in study.left])
        results = fresh
        if n == 0:
            assert list((fresh / "smoke" / "models" / "distances").glob("q-reach-*.checkpoint.pt"))
    assert left == [["a1_distance", "a2_mpc"], ["a2_mpc"], []]
    assert set(got) == {"a1_distance", "a2_mpc"}
    for n, est in enumerate(said):  # the time estimated against the time left then, the bytes against those written
        assert not est.unknown, est.unknown
        assert 1 / FACTOR < est.seconds / sum(took[n:]) < FACTOR, (n, est.seconds, took)
        assert 1 / FACTOR < est.disk / wrote[n] < FACTOR, (n, est.disk, wrote)
    for notebook, rec in got.items():
        assert _science(rec) == _science(records[notebook, "reach"]), notebook
    a2 = got["a2_mpc"]  # its goals, played over two invocations, each named by the machine that played it
    [(played_on, n)] = a2["goals_by_machine"].items()
    threads = int(scheduler._threads(2))  # what each of two workers computes with
    assert played_on == label({**machine(), "torch_threads": threads})
    assert n >= sum(len(r["per_goal"]) for r in a2["runs"].values())
    # the Q-distance trained once over two machines, the video model once: each kept, read by what came later
    assert [m["trained_here"] for m in got["a1_distance"]["models"]] == [True]
    assert {m["path"].split("/")[1]: m["trained_here"] for m in a2["models"]} == {"distances": False, "video": False}
    assert not list((results / "smoke" / "models").rglob("*.checkpoint.pt"))
    assert not (results / "smoke" / "progress" / "a2_mpc-reach-s0").exists()
    # each invocation's log names the run its bound stopped and how long it had run
    logged = json.loads((results / "smoke" / "runner.json").read_text())["invocations"][-3:]
    assert [sorted(i.get("stopped", {})) for i in logged] == [["a1_distance-reach-s0"], ["a2_mpc-reach-s0"], []]
    assert all(s > 0 for i in logged for s in i.get("stopped", {}).values())
    # and the machine and compute path its runs ran on (a local cluster: this machine)
    here = machine()
    assert {i["machine"] for i in logged} == {f"{here['cpu']} (cpu, {here['aten_capability']}, {here['auto_precision']})"}
