"""Random-policy data: the filtered noise, determinism across workers, resume, splits."""
import shutil
from pathlib import Path

import numpy as np
import pytest

from mbold.core import cache
from mbold.data import dataset
from mbold.data.dataset import CollectConfig, collect, filtered_noise, split_indices


@pytest.mark.parametrize("beta", [0.5, 0.2])
def test_filtered_noise_stationary_std(beta):
    sigma = np.array([0.6, 0.6, 0.3, 0.15])
    u = filtered_noise(np.random.default_rng(0), 60, sigma, beta, shape=(20_000,))
    late = u[:, 40:].reshape(-1, 4)  # past the start-up transient
    np.testing.assert_allclose(late.std(0), np.sqrt(beta / (2 - beta)) * sigma, rtol=0.02)
    np.testing.assert_allclose(late.mean(0), 0.0, atol=0.01)
    # consecutive steps are correlated with coefficient 1 - beta
    corr = np.corrcoef(u[:, 50, 0], u[:, 51, 0])[0, 1]
    assert abs(corr - (1 - beta)) < 0.03


def test_filtered_noise_recursion():
    rng = np.random.default_rng(1)
    u = filtered_noise(rng, 5, [1.0], 0.5)
    n = np.random.default_rng(1).normal(size=(5, 1))
    expect, prev = [], 0.0
    for t in range(5):
        prev = 0.5 * n[t, 0] + 0.5 * prev
        expect.append(prev)
    np.testing.assert_allclose(u[:, 0], expect)


def test_same_seed_same_bytes_whatever_the_workers(tmp_path):
    cfg = CollectConfig(task="push", episodes=4, seed=5, shard_size=2)
    one = collect(cfg, tmp_path / "one", workers=1)
    two = collect(cfg, tmp_path / "two", workers=2)
    for k in dataset.FIELDS:
        a, b = np.asarray(getattr(one, k)), np.asarray(getattr(two, k))
        assert a.tobytes() == b.tobytes(), k
    assert one.images.shape == (4, 31, 64, 64, 3) and one.actions.shape == (4, 30, 4)
    assert np.abs(one.actions).max() <= 1.0
    other = collect(CollectConfig(task="push", episodes=4, seed=6, shard_size=2), tmp_path / "other",
                    workers=1)
    assert not np.array_equal(other.actions, one.actions)


# The sha256 of each field (mbold.core.cache.checksum of its .npy, its first 16 digits), the
# rendered images included:
# - "two": two episodes of seed 0. Measured on AMD EPYC (AVX2); the cpu preset's reaching
#   dataset collected there agrees with the committed Intel AMX run in every statistic of its
#   states and test goals and in every frame of its GIFs and figures (docs/machines.md).
# - "cpu": the cpu preset's first shard (episodes 0-99 of seed 0: a shard's episodes are seeded
#   by their index alone, so it is the first shard of the preset's 3000), the dataset a machine
#   without the cache collects again for a run that goes on there. Measured on AMD EPYC with
#   AVX-512 and AVX512_BF16 (about 50 s for the three on 2 cores).
SAME_ON_EVERY_CPU = {
    ("two", "reach"): {"images": "fd5029f6058e7d7b", "actions": "b4ce66d0df37c90e", "state": "c5a9870395aa1043"},
    ("two", "push"): {"images": "c05613c05c028b3a", "actions": "b4ce66d0df37c90e", "state": "68c9c544af01e7be"},
    ("two", "door"): {"images": "d14de7cfc2909fad", "actions": "308d38bc15e4c316", "state": "a565a01fa631b127"},
    ("cpu", "reach"): {"images": "4844039a87ad1e2e", "actions": "ba2e6a1b37b1b1b9", "state": "49b5e9ff460dacfc"},
    ("cpu", "push"): {"images": "71a1a124af45be36", "actions": "ba2e6a1b37b1b1b9", "state": "9d9a7faa8252a80d"},
    ("cpu", "door"): {"images": "a777c61308e27f94", "actions": "622d256f674319aa", "state": "9a1cf573dcf52694"},
}


@pytest.mark.parametrize("which, task", list(SAME_ON_EVERY_CPU))
def test_a_dataset_is_the_same_bytes_on_every_cpu(tmp_path, which, task):
    from mbold.study.presets import Presets
    from mbold.study.runner import ROOT

    if which == "two":
        cfg, workers = CollectConfig(task=task, episodes=2, seed=0, shard_size=2), 1
    else:
        shared = {**Presets(ROOT).load_params("cpu", "a3_environments")[1]["study"]["dataset"], "task": task}
        cfg, workers = CollectConfig(**{**shared, "episodes": CollectConfig(**shared).shard_size}), 2
    ds = collect(cfg, tmp_path / task, workers=workers)
    assert {k: ds.meta["checksums"][k][:16] for k in SAME_ON_EVERY_CPU[which, task]} == SAME_ON_EVERY_CPU[which, task]


def test_interrupted_collection_resumes(tmp_path):
    cfg = CollectConfig(task="reach", episodes=4, seed=0, shard_size=2)
    root = tmp_path / "ds"
    (root / "shards").mkdir(parents=True)
    dataset._collect_shard((cfg, 0, root / "shards" / "00000.npz", 1))  # as if stopped after shard 0
    (root / "shards" / ".00001.npz.abc.tmp").write_bytes(b"half-written")  # a write cut short
    resumed = collect(cfg, root, workers=1)
    assert resumed.meta["collected_episodes"] == 4 and resumed.meta["collect_seconds"] > 0  # both shards' time
    fresh = collect(cfg, tmp_path / "fresh", workers=1)
    assert np.asarray(resumed.images).tobytes() == np.asarray(fresh.images).tobytes()
    assert not (root / "shards").exists() and not list(root.rglob("*.tmp"))


def test_a_collection_cut_between_its_last_shard_and_its_meta_resumes(tmp_path, monkeypatch):
    """Every shard written and joined, the process gone before ``meta.json``: the next
    run joins again and records the whole collection's time (not zero episodes, not NaN)."""
    cfg = CollectConfig(task="reach", episodes=3, seed=0, shard_size=2)
    root = tmp_path / "ds"
    real = cache.atomic_write_text

    def cut(target, text):
        if Path(target).name == "meta.json":
            raise KeyboardInterrupt
        real(target, text)

    monkeypatch.setattr(cache, "atomic_write_text", cut)
    with pytest.raises(KeyboardInterrupt):
        collect(cfg, root, workers=1)
    assert len(list((root / "shards").glob("*.npz"))) == 2 and (root / "images.npy").exists()
    monkeypatch.setattr(cache, "atomic_write_text", real)
    ds = collect(cfg, root, workers=1)
    assert ds.meta["collected_episodes"] == 3 and 0 < ds.meta["collect_seconds"] < 60
    assert np.asarray(ds.images).tobytes() == np.asarray(collect(cfg, tmp_path / "fresh", workers=1).images).tobytes()


def test_a_full_disk_is_a_clear_error_before_collecting(tmpfs):
    """A cache too small for the dataset: an error naming the folder and the space
    needed, before any episode is simulated, and nothing left behind."""
    disk = tmpfs(1 << 20)
    cfg = CollectConfig(task="reach", episodes=3, seed=0, shard_size=2)
    with pytest.raises(cache.DiskFull, match=r"ds: not enough free space for the reach dataset of 3 episodes: it "
                                             r"needs 2\.\d MB more, 1\.0 MB are free"):
        collect(cfg, disk / "ds", workers=1)
    assert not list((disk / "ds").rglob("*.npz")) and not list((disk / "ds").rglob("*.tmp"))


def test_a_disk_that_fills_up_while_joining_is_a_clear_error_and_the_next_run_resumes(tmpfs, monkeypatch):
    """The space checked at the start is taken by something else before the join: the
    join fails with an error naming the folder (not a SIGBUS through its memory map),
    leaves no temporary file, and once space is freed the next run joins the kept
    shards into the same dataset."""
    disk = tmpfs(3 << 20)
    cfg = CollectConfig(task="reach", episodes=3, seed=0, shard_size=2)
    real = dataset._join

    def filled_meanwhile(*args):
        (disk / "other").write_bytes(bytes(int(shutil.disk_usage(disk).free) - (200 << 10)))
        return real(*args)

    monkeypatch.setattr(dataset, "_join", filled_meanwhile)
    with pytest.raises(cache.DiskFull, match=r"ds: the disk filled up while joining the shards"):
        collect(cfg, disk / "ds", workers=1)
    assert not list((disk / "ds").rglob("*.tmp")) and len(list((disk / "ds" / "shards").glob("*.npz"))) == 2
    monkeypatch.setattr(dataset, "_join", real)
    (disk / "other").unlink()
    ds = collect(cfg, disk / "ds", workers=1)
    assert ds.meta["collected_episodes"] == 3 and ds.meta["collect_seconds"] > 0
    assert not list((disk / "ds").rglob("*.tmp")) and not (disk / "ds" / "shards").exists()


def test_split_is_by_trajectory():
    s = split_indices(200, (0.9, 0.05, 0.05), seed=0)
    assert [len(s[k]) for k in ("train", "val", "test")] == [180, 10, 10]
    assert sorted(s["train"] + s["val"] + s["test"]) == list(range(200))


def test_bad_config_fails_before_collecting():
    with pytest.raises(ValueError, match=r"CollectConfig.task must be one of \['reach', 'push', 'door'\], got 'fly'"):
        CollectConfig(task="fly")
    with pytest.raises(ValueError, match="CollectConfig.episodes must be at least 1, got 0"):
        CollectConfig(episodes=0)


def test_a_damaged_dataset_is_named_moved_aside_and_collected_again(tmp_path, caplog):
    cfg = CollectConfig(task="reach", episodes=3, seed=0, shard_size=2)
    root = tmp_path / "ds"
    good = np.asarray(collect(cfg, root, workers=1).images).copy()
    images = root / "images.npy"
    size = images.stat().st_size
    with open(images, "r+b") as f:  # zeroed, same size
        f.seek(size - 4096)
        f.write(bytes(4096))
    with pytest.raises(cache.CorruptArtifact, match="images.npy: does not match the checksum"):
        dataset.Dataset(root)
    again = collect(cfg, root, workers=1)
    assert np.array_equal(np.asarray(again.images), good)
    assert (tmp_path / "ds.corrupt" / "images.npy").exists() and "collected again" in caplog.text
    (root / "images.npy").unlink()  # a field file deleted from the cache
    with pytest.raises(cache.CorruptArtifact, match="images.npy: missing"):
        dataset.Dataset(root)
    third = collect(cfg, root, workers=1)
    assert np.array_equal(np.asarray(third.images), good)


def test_a_truncated_shard_is_collected_again(tmp_path, caplog):
    cfg = CollectConfig(task="reach", episodes=4, seed=0, shard_size=2)
    root = tmp_path / "ds"
    (root / "shards").mkdir(parents=True)
    shard = root / "shards" / "00000.npz"
    dataset._collect_shard((cfg, 0, shard, 1))
    shard.write_bytes(shard.read_bytes()[:1000])
    ds = collect(cfg, root, workers=1)
    fresh = collect(cfg, tmp_path / "fresh", workers=1)
    assert np.asarray(ds.images).tobytes() == np.asarray(fresh.images).tobytes()
    assert "00000.npz cannot be read" in caplog.text


def test_the_cache_key_follows_the_code_not_its_docstrings(tmp_path, monkeypatch):
    from mbold.core import code

    pkg = tmp_path / "codepkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    mod, used = pkg / "m.py", pkg / "n.py"
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(code, "PACKAGE", "codepkg")  # the package whose imports a closure follows
    used.write_text("K = 1\n")
    mod.write_text('"""One docstring."""\nfrom codepkg import n\n\ndef f(x):\n    """Twice."""\n    return x + n.K  # a comment\n')
    assert code.closure("codepkg.m") == {"codepkg", "codepkg.m", "codepkg.n"}
    first = cache.code_digest("codepkg.m")
    mod.write_text('"""Another docstring."""\nfrom codepkg import n\n\ndef f(x):\n    """Changed."""\n    return x + n.K\n')
    assert cache.code_digest("codepkg.m") == first
    used.write_text("K = 2\n")  # a module it imports changed
    second = cache.code_digest("codepkg.m")
    assert second != first
    mod.write_text('"""Another docstring."""\nfrom codepkg import n\n\ndef f(x):\n    return x - n.K\n')
    assert cache.code_digest("codepkg.m") not in (first, second)
    with pytest.raises(ValueError, match="no source"):
        cache.code_digest("codepkg.absent")
    monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / "cache"))
    assert cache.path("k", "n", {"a": 1}, code="codepkg.m") != cache.path("k", "n", {"a": 1})

def test_a_digest_as_older_code_gave_it_leaves_out_the_modules_added_since(tmp_path, monkeypatch):
    """``code.digest_from`` over a record's module digests gives the digest the code then
    gave, after a module was split in two (the closure gained one the record does not know);
    a module the record lacks itself gives None."""
    from mbold.core import code

    pkg = tmp_path / "splitpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(code, "PACKAGE", "splitpkg")
    (pkg / "m.py").write_text("def f(x):\n    return x + 1\n\ndef g(x):\n    return 2 * x\n")
    then = code.digest("splitpkg.m")
    known = code.digests(code.closure("splitpkg.m"))  # what a record of then keeps
    (pkg / "g.py").write_text("def g(x):\n    return 2 * x\n")
    (pkg / "m.py").write_text("from splitpkg.g import g  # noqa: F401\n\ndef f(x):\n    return x + 1\n")
    assert code.closure("splitpkg.m") == {"splitpkg", "splitpkg.m", "splitpkg.g"}
    assert code.digest("splitpkg.m") != then
    assert code.digest_from(known, "splitpkg.m") == then  # the record's digests, the new module left out
    assert code.digest_from(known, "splitpkg.g") is None
