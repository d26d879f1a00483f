"""A.2: the video model's shapes, the scheduled-sampling schedule, and that a
training step lowers its loss on a fixed batch."""
import numpy as np
import torch

from mbold.planning.video import VideoConfig, VideoLearner, to_float, to_uint8, windows


def batch(n=4, seed=0):
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 256, (n, 1, 64, 64, 3))
    images = np.clip(base + np.arange(15)[None, :, None, None, None] * 4, 0, 255).astype(np.uint8)
    return {"images": images, "actions": rng.uniform(-1, 1, (n, 14, 4)).astype(np.float32)}


def test_shapes_of_rollout_and_predict():
    torch.manual_seed(0)
    v = VideoLearner(VideoConfig(width=4, cdna_kernels=2))
    b = batch()
    pred = v.model.rollout(to_float(torch.as_tensor(b["images"])), torch.as_tensor(b["actions"]))
    assert pred.shape == (4, 14, 3, 64, 64) and pred.min() >= 0 and pred.max() <= 1
    out = v.predict(b["images"][0, :2], b["actions"][0, :1], np.zeros((7, 13, 4)))
    assert out.shape == (7, 13, 64, 64, 3) and out.dtype == torch.uint8
    # the same actions imagine the same frames, to a level: the rows of a batch are split
    # over torch's threads, and the kernels' sums round by where the split falls
    assert (out[0].int() - out[6].int()).abs().max() <= 1
    assert torch.equal(v.imagine(b["images"][0, :2], b["actions"][0, :1], np.zeros((7, 13, 4))), out[:, -1])


def test_predict_reads_the_context_as_the_training_rollout_does():
    """predict reads the shared context once at batch 1; the frames it imagines are the
    training rollout's for the same window, for both kinds of model."""
    for kernels, at in ((0, "bottleneck"), (2, "bottleneck"), (0, "every_layer")):
        torch.manual_seed(0)
        v = VideoLearner(VideoConfig(width=4, cdna_kernels=kernels, actions_at=at), inference_dtype=torch.float32)
        v.model.eval()
        b = batch(3)
        acts = b["actions"][:, 1:]  # each sample's own 13 actions after the shared context
        b["images"][:, :2] = b["images"][0, :2]
        b["actions"][:, 0] = b["actions"][0, 0]
        frames, actions = to_float(torch.as_tensor(b["images"])), torch.as_tensor(b["actions"])
        with torch.no_grad():
            expected = to_uint8(v.model.rollout(frames, actions)[:, 1:])
        out = v.predict(b["images"][0, :2], b["actions"][0, :1], acts)
        assert (out.int() - expected.int()).abs().max() <= 1


def test_actions_at_every_layer_reach_the_frame_past_the_bottleneck():
    """With the 8 x 8 ConvLSTM's action weights zeroed, the first predicted frame
    no longer depends on the action where it enters there alone, and still does where
    it enters every layer; the bottleneck model keeps its layers' shapes."""
    b = batch(1)
    frames = to_float(torch.as_tensor(b["images"][:, :2]))
    first = {}
    for at in ("bottleneck", "every_layer"):
        torch.manual_seed(0)
        m = VideoLearner(VideoConfig(width=4, cdna_kernels=0, actions_at=at)).model.eval()
        with torch.no_grad():
            m.l3.conv.weight[:, 16:20].zero_()  # the action's 4 channels after the 4 * width features
            preds = [m.step(frames[:, 1], torch.full((1, 4), v), frames[:, 0])[0] for v in (-1.0, 1.0)]
        first[at] = (preds[0] - preds[1]).abs().max().item()
        if at == "bottleneck":
            assert m.e2.in_channels == 4 and m.head.in_channels == 8
    assert first["bottleneck"] == 0.0 and first["every_layer"] > 1e-4, first


def test_bfloat16_imagination_stays_within_a_few_levels_of_float32():
    for kernels in (0, 2):
        torch.manual_seed(0)
        v = VideoLearner(VideoConfig(width=8, cdna_kernels=kernels), inference_dtype=torch.bfloat16)
        b = batch(1)
        acts = np.random.default_rng(1).uniform(-1, 1, (16, 13, 4))
        fast = v.predict(b["images"][0, :2], b["actions"][0, :1], acts).int()
        v.inference_dtype = torch.float32
        exact = v.predict(b["images"][0, :2], b["actions"][0, :1], acts).int()
        diff = (fast - exact).abs().float()
        assert diff.mean() < 0.1 and diff.max() <= 4, (kernels, diff.mean(), diff.max())
        v.update(batch())  # an update retires the bfloat16 copy: it must follow the new weights
        v.inference_dtype = torch.bfloat16
        after = v.predict(b["images"][0, :2], b["actions"][0, :1], acts).int()
        assert not torch.equal(after, fast)


def test_a_training_step_lowers_the_loss_on_a_fixed_batch():
    torch.manual_seed(0)
    v = VideoLearner(VideoConfig(width=4, cdna_kernels=2))
    b = batch()
    frames, actions = to_float(torch.as_tensor(b["images"])), torch.as_tensor(b["actions"])
    before = v.loss(frames, actions, 0.0).item()
    for _ in range(3):
        v.update(b)
    assert v.loss(frames, actions, 0.0).item() < before


def test_scheduled_sampling_decays_from_true_frames():
    v = VideoLearner(VideoConfig(width=4, sampling_k=100.0))
    first = v.true_prob()
    v.updates = 2000
    assert first > 0.99 and v.true_prob() < 0.01


class TinyDataset:
    def __init__(self):
        self.images = np.arange(3 * 31, dtype=np.uint8).reshape(3, 31, 1, 1, 1) * np.ones((1, 1, 64, 64, 3), np.uint8)
        self.actions = np.arange(3 * 30, dtype=np.float32).reshape(3, 30, 1) * np.ones((1, 1, 4), np.float32)

    def split(self, name):
        return np.array([0, 2])


def test_windows_are_consecutive_frames_with_their_actions():
    ds = TinyDataset()
    w = windows(ds, "train", np.random.default_rng(0), 20)
    assert w["images"].shape == (20, 15, 64, 64, 3) and w["actions"].shape == (20, 14, 4)
    f = w["images"][:, :, 0, 0, 0].astype(int)
    assert np.all(np.diff(f, axis=1) == 1)
    assert np.all(w["actions"][:, :, 0] == f[:, :-1] - (f[:, :1] // 31) * 1)  # a_t goes with frame t
    assert set((f[:, 0] // 31).tolist()) <= {0, 2}


class KeyedDataset(TinyDataset):
    task = "reach"
    key = {"tiny": 1}


def test_fit_logs_a_closed_loop_validation_curve_and_continues_a_shorter_run_as_a_longer_one(tmp_path):
    from dataclasses import replace

    from mbold.learning import train
    from mbold.planning import video

    ds = KeyedDataset()
    cfg = VideoConfig(width=4, cdna_kernels=0, batch_size=2, iterations=4, sampling_k=2.0, precision="float32",
                      log_every=1, checkpoint_every=2, validate_every=2, validate_windows=3)
    short, log = video.fit(ds, cfg)
    assert log.loc[log["val/l1"].notna(), "update"].tolist() == [2, 4]
    assert (log["val/l1"].dropna() > 0).all() and log["val/psnr_last"].notna().sum() == 2
    longer = replace(cfg, iterations=8)
    target = video.run_dir(ds, longer, make=False)
    assert not train.continue_from(tmp_path / "never-trained", target)
    assert train.continue_from(video.run_dir(ds, cfg, make=False), target)
    assert not train.continue_from(video.run_dir(ds, cfg, make=False), target)  # it has a state now
    continued, log8 = video.fit(ds, longer)
    assert log8["update"].tolist() == list(range(1, 9))
    scratch, _ = video.fit(ds, replace(longer, log_every=2))  # 8 updates from scratch
    for a, b in zip(continued.model.state_dict().values(), scratch.model.state_dict().values()):
        assert torch.equal(a, b)
    assert any(not torch.equal(a, b) for a, b in zip(short.model.state_dict().values(),
                                                      continued.model.state_dict().values()))


def test_validate_every_must_be_a_multiple_of_log_every():
    import pytest

    with pytest.raises(ValueError, match="validate_every"):
        VideoConfig(log_every=50, validate_every=120)


def test_a_run_refuses_a_video_model_other_than_the_one_its_a2_record_planned_with():
    """``from_record`` gives back the model its record planned with, known by the
    weights' digest; a model trained from another seed (what another kind of machine
    trains from the same one) is refused, naming the record and where it was trained."""
    from dataclasses import asdict

    import pytest

    from mbold.planning import video

    ds = KeyedDataset()
    cfg = VideoConfig(width=4, cdna_kernels=0, batch_size=2, iterations=2, sampling_k=2.0, precision="float32")
    planned, _ = video.fit(ds, cfg)
    record = {"video": {"config": asdict(cfg), "seed": 0, "digest": video.digest(planned)},
              "machine": {"cpu": "Some CPU"}, "preset": "cpu", "task": "reach", "seed": 0}
    assert video.digest(video.from_record(ds, record)) == record["video"]["digest"]
    other, _ = video.fit(ds, cfg, seed=1)
    assert video.digest(other) != record["video"]["digest"]
    with pytest.raises(RuntimeError, match=r"not the one a2_mpc-reach-s0 planned with .*trained on Some CPU.*"
                                           r"--preset cpu --notebook a2_mpc --tasks reach --seeds 0 --force"):
        video.check_shared(other, record)
    video.check_shared(other, {"video": {"seed": 0}})  # an older record, with no digest: nothing to check
