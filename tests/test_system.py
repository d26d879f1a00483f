"""What a record says of its machine, and the MBOLD_FLOAT32_AVX2 switch that makes any
machine compute as an AVX2-only CPU does."""
import json
import os
import subprocess
import sys
from pathlib import Path
from dataclasses import dataclass

import torch

from mbold.learning import compute, train
from mbold.study.machine import machine

PROBE = ("import json, os, mbold, torch; from mbold.study.machine import machine; "
         "print(json.dumps({**machine(), 'env': {k: os.environ.get(k) for k in "
         "('ATEN_CPU_CAPABILITY', 'ONEDNN_MAX_CPU_ISA', 'MKL_ENABLE_INSTRUCTIONS')}}))")


def probe(**env) -> dict:
    clean = {k: v for k, v in os.environ.items()
             if k not in ("MBOLD_FLOAT32_AVX2", "ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA", "MKL_ENABLE_INSTRUCTIONS")}
    out = subprocess.run([sys.executable, "-c", PROBE], env={**clean, **env}, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_machine_block_names_the_cpu_kernels_precision_and_versions():
    m = machine()
    assert m["cpu"] and m["cores"] >= 1 and m["torch_threads"] >= 1
    assert m["aten_capability"] == torch.backends.cpu.get_cpu_capability()
    assert m["auto_precision"] == ("bfloat16" if compute.fast_dtype(torch.device("cpu")) == torch.bfloat16 else "float32")
    assert m["torch"] == torch.__version__ and m["mujoco"] and m["numpy"]
    json.dumps(m)  # it goes into a JSON record


def test_the_switch_takes_float32_and_avx2_kernels():
    on = probe(MBOLD_FLOAT32_AVX2="1")
    assert on["float32_avx2"] and on["auto_precision"] == "float32"
    assert on["aten_capability"] in ("AVX2", "DEFAULT")  # AVX2, or less on a CPU without it
    assert on["env"] == {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2", "MKL_ENABLE_INSTRUCTIONS": "AVX2"}
    off = probe(MBOLD_FLOAT32_AVX2="0")
    assert not off["float32_avx2"] and off["env"]["ATEN_CPU_CAPABILITY"] is None
    assert off["auto_precision"] == ("bfloat16" if off["native_bfloat16"] else "float32")
    mine = probe(MBOLD_FLOAT32_AVX2="1", ATEN_CPU_CAPABILITY="default")  # the user's own choice stays
    assert mine["env"]["ATEN_CPU_CAPABILITY"] == "default" and mine["aten_capability"] == "DEFAULT"


@dataclass
class Config:
    precision: str = "auto"


class Data:
    key = "d"


def test_a_cache_key_holds_the_precision_the_model_computes_in(monkeypatch):
    cpu = torch.device("cpu")
    monkeypatch.setattr(compute, "fast_dtype", lambda device: torch.bfloat16)
    native = train.cache_key(Config(), Data(), 0, cpu)
    monkeypatch.setattr(compute, "fast_dtype", lambda device: torch.float32)
    other = train.cache_key(Config(), Data(), 0, cpu)
    assert native["precision"] == "bfloat16" and other["precision"] == "float32" and native != other
    assert train.cache_key(Config("float32"), Data(), 0, cpu)["precision"] == "float32"


def test_a_learners_cost_is_counted_by_the_costs_open_when_it_is_measured():
    """``train.measure`` reports to whoever listens: a ``LearnerCosts`` block collects
    what was measured while it was open, and nothing once it is closed."""
    from mbold.study.session import LearnerCosts

    rows = [{"update": 10, "seconds": 1.0}, {"update": 20, "seconds": 3.0}]
    train.measure("before", Config(), "iterations", rows, parameters=5, trained=True)
    with LearnerCosts() as outer:
        first = train.measure("first", Config(), "iterations", rows, parameters=5, trained=True)
        with LearnerCosts() as inner:
            train.measure("second", Config(), "iterations", rows[:1], parameters=7, trained=False)
    train.measure("after", Config(), "iterations", rows, parameters=5, trained=True)
    assert [c["learner"] for c in outer.learners] == ["first", "second"]
    assert [c["learner"] for c in inner.learners] == ["second"]
    assert first == {"learner": "first", "config": "Config", "count": "iterations", "updates": 20, "seconds": 3.0,
                     "seconds_per_update": 0.2, "parameters": 5, "trained_here": True}
    assert inner.learners[0]["seconds_per_update"] == 0.1  # one row: over all its updates
    assert outer not in train.COSTS.handlers and inner not in train.COSTS.handlers
    first, second = LearnerCosts().__enter__(), LearnerCosts().__enter__()
    first.__exit__(None, None, None)  # closed in the other order than opened (sessions collected)
    train.measure("late", Config(), "iterations", rows, parameters=5, trained=True)
    second.__exit__(None, None, None)
    assert [c["learner"] for c in second.learners] == ["late"] and not first.learners


def test_the_device_and_progress_bars_are_the_runs_context_and_a_session_sets_them_while_open(capsys, tmp_path):
    import pytest

    from mbold.core import context
    from mbold.study.session import Session

    with context.using(device="meta", progress=True):
        assert compute.device() == torch.device("meta") and compute.device("cpu") == torch.device("cpu")
        with context.using(progress=False):
            assert context.current() == context.Context(device="meta", progress=False)
        assert context.current().progress
    assert context.current().device == "cpu"  # the tests' own (conftest.py)
    with pytest.raises(TypeError, match="devcie"):
        context.enter(devcie="cpu")
    nb = Session("a3_environments", "reach", 0, "smoke", study={"device": "meta"})
    assert compute.device() == torch.device("meta")
    nb.close()
    assert compute.device() == torch.device("cpu")
    with context.using(progress=True):  # the training loop draws its bar only where the context says so
        train.loop(_Still(), lambda rng: {}, 1, tmp_path / "shown", log_every=1, desc="shown")
    with context.using(progress=False):
        train.loop(_Still(), lambda rng: {}, 1, tmp_path / "hidden", log_every=1, desc="hidden")
    err = capsys.readouterr().err
    assert "shown" in err and "hidden" not in err


class _Still:
    """A learner with nothing to learn."""

    device = torch.device("cpu")

    def update(self, batch):
        return {"loss": 0.0}

    def checkpoint(self):
        return {}

    def restore(self, ckpt):
        pass


class _Line(train.Learner):
    """y = w x by least squares, in the shape ``train.train`` drives."""

    def __init__(self, device):
        super().__init__(torch.nn.Linear(1, 1), lr=0.05, device=device)
        self.calls = 0

    def loss(self, b):
        self.calls += 1
        return ((self.net(b["x"]) - 3 * b["x"]) ** 2).mean(), {"mse": 0.0}


@dataclass
class _LineConfig:
    iterations: int = 20
    log_every: int = 5
    checkpoint_every: int = 10


def test_a_model_kept_in_the_results_is_read_on_a_machine_without_it_and_an_edited_one_is_refused(tmp_path,
                                                                                                   monkeypatch):
    import numpy as np
    import pytest

    from fakes import FakeDataset
    from mbold.core import cache, context
    from mbold.study.session import LearnerCosts, ModelsKept

    def batches(rng):
        return {"x": rng.normal(size=(16, 1)).astype(np.float32)}

    def trained(cache_dir):
        monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / cache_dir))
        made = []
        with context.using(models=str(tmp_path / "results" / "models")), LearnerCosts() as costs, \
                ModelsKept() as kept:
            learner, log = train.train(lambda dev: made.append(_Line(dev)) or made[-1], batches, _LineConfig(),
                                       FakeDataset(), 0, "toys", "line", "line")
        return learner, log, made[-1].calls, costs.learners, kept.models

    first, log, calls, costs, kept = trained("machine-1")
    assert calls == 20 and costs[0]["trained_here"] and kept[0]["trained_here"]
    [path] = (tmp_path / "results" / "models" / "toys").glob("line-reach-*.safetensors")
    assert kept[0]["path"] == str(path) and kept[0]["sha256"] == cache.checksum(path)
    assert open(path, "rb").read(8) != b"PK\x03\x04"  # no zip of pickles: safetensors' header
    again, log2, calls2, costs2, kept2 = trained("machine-2")  # an empty cache
    assert calls2 == 0 and not costs2[0]["trained_here"] and not kept2[0]["trained_here"]
    assert costs2[0]["updates"] == costs[0]["updates"] == 20 and log2.equals(log)
    assert torch.equal(again.net.weight, first.net.weight)
    blob = bytearray(path.read_bytes())
    blob[-1] ^= 1  # one bit of the weights changed
    path.write_bytes(bytes(blob))
    with pytest.raises(cache.CorruptArtifact, match=r"line-reach-.*safetensors: not the model that was kept"):
        trained("machine-3")


def test_a_forced_run_trains_again_a_kept_model_no_other_record_lists(tmp_path, monkeypatch):
    """A model edited with its sidecar's SHA-256 rewritten reads as kept; under ``run --force``
    (the run context's ``remake``) it is trained again and kept over, unless another run's
    record lists it as it is."""
    import json

    import numpy as np

    from fakes import FakeDataset
    from mbold.core import cache, context
    from mbold.learning import store

    def batches(rng):
        return {"x": rng.normal(size=(16, 1)).astype(np.float32)}

    def trained(cache_dir, remake=None):
        monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / cache_dir))
        made = []
        with context.using(models=str(tmp_path / "results" / "models"), remake=remake):
            learner, _ = train.train(lambda dev: made.append(_Line(dev)) or made[-1], batches, _LineConfig(),
                                     FakeDataset(), 0, "toys", "line", "line")
        return learner, made[-1].calls

    first, _ = trained("machine-1")
    [path] = (tmp_path / "results" / "models" / "toys").glob("line-reach-*.safetensors")
    honest = cache.checksum(path)
    from safetensors.torch import load, save

    forged = {k: v + 1.0 for k, v in load(path.read_bytes()).items()}
    blob = save(forged, metadata={"learner": "line"})
    path.write_bytes(blob)
    side = json.loads(store.sidecar(path).read_text())
    store.sidecar(path).write_text(json.dumps({**side, "sha256": cache.checksum(path)}))
    read, calls = trained("machine-2")  # a plain run reads it: the seal is consistent
    assert calls == 0 and not torch.equal(read.net.weight, first.net.weight)
    vouched, calls = trained("machine-3", remake=(cache.checksum(path),))  # another record lists it as it is
    assert calls == 0
    again, calls = trained("machine-4", remake=(honest,))  # no record lists the forged file: trained again
    assert calls == 20 and torch.equal(again.net.weight, first.net.weight) and cache.checksum(path) == honest


def test_a_model_named_anew_by_an_alias_is_read_through_it_and_its_bytes_are_kept_once(tmp_path, monkeypatch):
    """Where today's code names a kept model otherwise (a requalification found it trains the
    same model), ``<today's name>.alias`` names the file: the run reads it through the alias and
    trains nothing; an alias that names no model of the folder is refused, naming it."""
    import numpy as np
    import pytest

    from fakes import FakeDataset
    from mbold.core import cache, context
    from mbold.learning import store

    def batches(rng):
        return {"x": rng.normal(size=(16, 1)).astype(np.float32)}

    def trained(cache_dir):
        monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / cache_dir))
        made = []
        with context.using(models=str(tmp_path / "results" / "models")):
            learner, _ = train.train(lambda dev: made.append(_Line(dev)) or made[-1], batches, _LineConfig(),
                                     FakeDataset(), 0, "toys", "line", "line")
        return learner, made[-1].calls

    first, _ = trained("machine-1")
    folder = tmp_path / "results" / "models" / "toys"
    [path] = folder.glob("line-reach-*.safetensors")
    kept = folder / "line-reach-0123456789ab.safetensors"  # the name older code gave it
    path.rename(kept)
    store.sidecar(path).rename(store.sidecar(kept))
    store.alias(path, kept, cache.checksum(kept))
    read, calls = trained("machine-2")
    assert calls == 0 and torch.equal(read.net.weight, first.net.weight)
    assert sorted(p.name for p in folder.glob("*.safetensors")) == [kept.name]  # nothing copied
    path.with_suffix(".alias").write_text('{"model": "../elsewhere.safetensors"}')
    with pytest.raises(cache.CorruptArtifact, match=r"\.alias: names '\.\./elsewhere"):
        trained("machine-3")


@dataclass
class _KeptAlong(train.Schedule):
    iterations: int = 20
    log_every: int = 5
    checkpoint_every: int = 10


def test_a_model_kept_along_training_is_the_model_of_that_many_updates(tmp_path, monkeypatch):
    """``keep_at: [10]`` in a run of 20 updates keeps, after update 10, the very file a run of
    10 updates keeps (``cfg.at(10)``), under the same name, and leaves the final model's name as
    it is without it; a ``keep_at`` that is no logged update before the last is refused first."""
    import numpy as np
    import pytest

    from fakes import FakeDataset
    from mbold.core import context
    from mbold.study.session import ModelsKept

    def batches(rng):
        return {"x": rng.normal(size=(16, 1)).astype(np.float32)}

    listed = {}

    def trained(name, cfg, cache_dir=None):
        monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / (cache_dir or name) / "cache"))
        made = []
        with context.using(models=str(tmp_path / name / "models")), ModelsKept() as kept:
            train.train(lambda dev: made.append(_Line(dev)) or made[-1], batches, cfg, FakeDataset(), 0, "toys",
                        "line", "line")
        listed[name] = sorted({Path(m["path"]).name for m in kept.models})
        return {p.name: p.read_bytes() for p in (tmp_path / name / "models" / "toys").glob("*.safetensors")}

    along = trained("along", _KeptAlong(keep_at=(10,)))
    final = trained("final", _KeptAlong())
    short = trained("short", _KeptAlong(iterations=10))
    assert len(along) == 2 and set(along) == set(final) | set(short)
    assert along == {**final, **short}  # byte for byte
    assert listed["along"] == sorted(along)  # the run's record lists the model kept along the way
    (tmp_path / "along" / "models" / "toys" / next(iter(final))).unlink()  # the final model not kept: trained again
    trained("along", _KeptAlong(keep_at=(10,)), cache_dir="along-again")
    assert listed["along"] == sorted(along)  # the model kept at 10 is there from before, and listed
    with pytest.raises(ValueError, match=r"_KeptAlong.keep_at: 7 is not an update before the last \(20\)"):
        trained("wrong", _KeptAlong(keep_at=(7,)))


def test_a_config_made_again_from_its_record_takes_its_lists_as_the_tuples_they_were():
    """A record keeps a config as JSON (``asdict``: tuples become lists); the config made again
    from it (``QConfig(**record["config"])``, as a2 reads a1's) is the config that was recorded."""
    import json
    from dataclasses import asdict

    from mbold.distances.qfunction import QConfig

    cfg = QConfig(keep_at=(8000, 25000))
    again = QConfig(**json.loads(json.dumps(asdict(cfg))))
    assert again == cfg and again.keep_at == (8000, 25000)
