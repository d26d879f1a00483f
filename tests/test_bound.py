"""A run bounded in time (``python -m mbold run --for``): what starts before a deadline,
what stops at it, and how the next invocation, on any machine, goes on from there."""
import time
from dataclasses import dataclass

import numpy as np
import pytest
import torch

from mbold.core import context
from mbold.learning import train
from mbold.study import runner
from test_system import _Line, _LineConfig


def test_the_time_left_is_checked_only_where_there_is_a_deadline():
    context.ensure_time(1e9, "anything")  # no deadline: everything starts
    with context.using(deadline=time.time() + 60):
        context.ensure_time(30, "a goal of 30 s")
        context.ensure_time(None, "a goal of unknown length")
        with pytest.raises(context.OutOfTime, match=r"a goal of 90 s would take about 90 s and \d+ s are left"):
            context.ensure_time(90, "a goal of 90 s")
    with context.using(deadline=time.time() - 1), pytest.raises(context.OutOfTime):
        context.ensure_time(None, "anything, once the deadline has passed")


@pytest.mark.parametrize("text, seconds", [("2h20m", 8400), ("90m", 5400), ("45s", 45), ("3600", 3600),
                                           ("1.5h", 5400), ("1h 5m 3s", 3903)])
def test_a_bound_is_read_as_hours_minutes_and_seconds(text, seconds):
    assert runner.duration(text) == seconds


@pytest.mark.parametrize("text", ["", "2d", "h", "20m2h", "-5m", "soon"])
def test_a_bound_that_is_no_duration_is_refused_naming_it(text):
    import argparse

    with pytest.raises(argparse.ArgumentTypeError, match="not a duration"):
        runner.duration(text)


class _LateLine(_Line):
    """test_system's line learner, whose run finds its deadline passed after update
    ``late_at`` (as if the time were spent there)."""

    def __init__(self, device, late_at: int | None = None):
        super().__init__(device)
        self.late_at = late_at

    def loss(self, b):
        if self.calls + 1 == self.late_at:
            context.enter(deadline=time.time() - 1)
        return super().loss(b)


def _batches(rng):
    return {"x": rng.normal(size=(16, 1)).astype(np.float32)}


def test_training_stopped_at_its_deadline_goes_on_on_another_machine_from_the_results(tmp_path, monkeypatch):
    """Stopped after update 3 (before the first checkpoint, at 10), the training
    checkpoints at its next log row (update 5) into the results; a machine with an empty cache goes on from
    there, and the model and log are those of an unbroken run; the checkpoint leaves
    the results once the model is kept."""
    from fakes import FakeDataset

    def trained(cache_dir, late_at=None):
        monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / cache_dir))
        made = []
        token = context.enter(models=str(tmp_path / "results" / "models"))
        try:
            learner, log = train.train(lambda dev: made.append(_LateLine(dev, late_at)) or made[-1], _batches,
                                       _LineConfig(), FakeDataset(), 0, "toys", "line", "line")
        finally:
            context.leave(token)
        return learner, log, made[-1].calls

    monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / "unbroken-cache"))
    with context.using(models=str(tmp_path / "unbroken" / "models")):
        whole, whole_log = train.train(lambda dev: _LateLine(dev), _batches, _LineConfig(), FakeDataset(), 0, "toys",
                                       "line", "line")
    with pytest.raises(context.OutOfTime, match=r"line reach s0: updates 6 to 10"):
        trained("machine-1", late_at=3)
    [carried] = (tmp_path / "results" / "models" / "toys").glob("line-reach-*.checkpoint.pt")
    assert torch.load(carried, weights_only=True)["iteration"] == 5
    assert not list((tmp_path / "results" / "models" / "toys").glob("*.safetensors"))  # not finished: not kept
    learner, log, calls = trained("machine-2")  # an empty cache: the results' checkpoint
    assert calls == 15 and torch.equal(learner.net.weight, whole.net.weight)
    assert log.drop(columns="seconds").equals(whole_log.drop(columns="seconds"))
    assert not carried.exists() and list((tmp_path / "results" / "models" / "toys").glob("*.safetensors"))


def test_a_kept_model_is_read_whatever_precision_this_machine_computes_in(tmp_path, monkeypatch):
    """The results keep one model per run: its name holds the precision as configured,
    the cache's folder the precision it computes in here."""
    from fakes import FakeDataset

    @dataclass
    class Cfg:
        precision: str = "auto"

    names = {}
    for resolved in ("bfloat16", "float32"):
        monkeypatch.setattr(train, "resolve", lambda precision, device, r=resolved: r)
        names[resolved] = (train.folder("toys", "line", Cfg(), FakeDataset(), 0, __name__, make=False).name,
                           train.folder("toys", "line", Cfg(), FakeDataset(), 0, __name__, make=False,
                                        portable=True).name)
    assert names["bfloat16"][0] != names["float32"][0] and names["bfloat16"][1] == names["float32"][1]


def test_a_kept_evaluation_starts_no_goal_after_its_deadline_and_goes_on_from_there(envs, tmp_path):
    """The deadline passes during goal 1: goal 2 does not start, goals 0 and 1 are kept,
    each row names the machine that played it, and the evaluation given the same file
    again (another machine) ends with the rows of an unbroken one."""
    from mbold.evaluate import evaluate
    from test_evaluate import Planner, reach_goals

    goals = reach_goals(envs["reach"])

    class Late(Planner):
        def reset(self, env, goal):
            if goal["index"] == 1:
                context.enter(deadline=time.time() - 1)
            super().reset(env, goal)

    whole = evaluate("reach", Planner(), goals, env=envs["reach"])
    kept = tmp_path / "kept.json"
    token = context.enter(machine="machine A")
    try:
        with pytest.raises(context.OutOfTime, match="goal 2 of cem on reach"):
            evaluate("reach", Late(), goals, env=envs["reach"], resume=kept)
    finally:
        context.leave(token)
    with context.using(machine="machine B"):
        rows = evaluate("reach", Planner(), goals, env=envs["reach"], resume=kept)
    assert [r.pop("machine") for r in rows] == ["machine A"] * 2 + ["machine B"] * 2
    assert rows == whole


def test_a_bound_too_short_to_start_a_run_is_refused_before_anything_runs(tmp_path, capsys):
    """``--for 1m`` could start nothing (no run starts in an invocation's last two minutes)
    and would exit 75 every time, a loop on 75 never ending: it is one line, exit 2."""
    assert runner.main(["run", "--preset", "smoke", "--results", str(tmp_path), "--for", "1m"]) == 2
    err = capsys.readouterr().err
    assert "--for must be longer than 120 s, got 60.0 seconds" in err and not (tmp_path / "smoke").exists()


def test_a_progress_folder_that_links_out_of_the_results_is_refused_and_left_alone(tmp_path):
    """``results/<preset>/progress`` made a link to a folder elsewhere: the runner refuses to
    clear a run's progress through it, naming the link, and the folder it points to keeps
    its files."""
    from mbold.study.execution import resumable
    from mbold.study.presets import StudyError

    elsewhere = tmp_path / "elsewhere"
    (elsewhere / "a3_environments-reach-s0").mkdir(parents=True)
    (elsewhere / "a3_environments-reach-s0" / "keep.txt").write_text("mine")
    (tmp_path / "results" / "smoke").mkdir(parents=True)
    (tmp_path / "results" / "smoke" / "progress").symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(StudyError, match=r"progress is a link \(to .*elsewhere\)"):
        resumable(tmp_path / "results" / "smoke" / "progress" / "a3_environments-reach-s0", {"fingerprint": "x"})
    assert (elsewhere / "a3_environments-reach-s0" / "keep.txt").read_text() == "mine"
