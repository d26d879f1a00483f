"""One step of the planner's video model (A.2: 200 imagined sequences, one thread)
through each inference engine at hand, against torch's eager path in the same run.

The planner spends its time here: a replanning step is 3 CEM iterations of up to 13
such steps. Measured for each model size of the presets (``video_model`` of a2):
milliseconds per step in torch eager (the baseline), ``torch.compile`` (inductor),
ONNX Runtime and OpenVINO (each when installed: ``pip install onnxruntime openvino``;
neither is in the lock file, since neither is used), the largest difference of their
frames from eager's, the step's FLOPs (``torch.utils.flop_counter``) and the GFLOP/s
each engine reaches against this core's practical float32 peak (a 2048 x 2048 matrix
product in torch, one thread); and eager's time per part of the step.

    python benchmarks/video_engines.py   ->   results/benchmarks/video_engines.json
"""
import argparse
import importlib.util
import tempfile
import time
from pathlib import Path

import mbold  # noqa: F401  (before torch: its thread settings)
import numpy as np
import torch
from torch import nn

from mbold.report import bench
from mbold.study.session import Session
from mbold.planning.video import VideoConfig, VideoModel

BATCH = 200  # Table 3: samples per CEM iteration
NAMES = ("frame", "action", "first", "h2", "c2", "h3", "c3")


class Step(nn.Module):
    """``VideoModel.step`` with its state as flat tensors, for the exporters."""

    def __init__(self, model: VideoModel):
        super().__init__()
        self.model = model

    def forward(self, frame, action, first, h2, c2, h3, c3):
        out, ((h2, c2), (h3, c3)) = self.model.step(frame, action, first, ((h2, c2), (h3, c3)))
        return out, h2, c2, h3, c3


def inputs(model: VideoModel) -> tuple:
    g = torch.Generator().manual_seed(0)
    frame, first = torch.rand(BATCH, 3, 64, 64, generator=g), torch.rand(BATCH, 3, 64, 64, generator=g)
    action = torch.rand(BATCH, 4, generator=g) * 2 - 1
    with torch.no_grad():
        _, ((h2, c2), (h3, c3)) = model.step(frame, action, first, None)
    return frame, action, first, h2, c2, h3, c3


def step_flops(step: Step, args: tuple) -> int:
    from torch.utils.flop_counter import FlopCounterMode

    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        step(*args)
    return counter.get_total_flops()


def engines(step: Step, args: tuple) -> dict:
    """name -> a function running one step, its output frame as a numpy array."""
    out = {"torch eager": lambda: step(*args)[0].numpy()}
    compiled = torch.compile(step, dynamic=False)
    out["torch.compile"] = lambda: compiled(*args)[0].numpy()
    if not (importlib.util.find_spec("onnxruntime") or importlib.util.find_spec("openvino")):
        return out
    path = Path(tempfile.mkdtemp(prefix="mbold-engines-")) / "step.onnx"
    try:  # the batch dimension dynamic: with a fixed one ONNX Runtime finds no GridSample kernel
        torch.onnx.export(step, args, str(path), input_names=list(NAMES), opset_version=17, dynamo=False,
                          output_names=["out", "h2_next", "c2_next", "h3_next", "c3_next"],
                          dynamic_axes={k: {0: "batch"} for k in NAMES})
    except Exception as e:  # the CDNA kernels' grouped convolution does not export so
        out["ONNX export"] = f"failed: {str(e).splitlines()[0][:120]}"
        return out
    feed = {k: v.numpy() for k, v in zip(NAMES, args)}
    if importlib.util.find_spec("onnxruntime"):
        import onnxruntime as ort

        so = ort.SessionOptions()
        so.intra_op_num_threads = so.inter_op_num_threads = 1
        sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
        out["ONNX Runtime " + ort.__version__] = lambda: sess.run(["out"], feed)[0]
    if importlib.util.find_spec("openvino"):
        import openvino as ov

        compiled_ov = ov.Core().compile_model(str(path), "CPU", {"INFERENCE_NUM_THREADS": 1,
                                                                 "PERFORMANCE_HINT": "LATENCY"})
        request = compiled_ov.create_infer_request()
        out["OpenVINO " + ov.__version__] = lambda: request.infer(feed)[compiled_ov.output(0)]
    return out


def parts(model: VideoModel, args: tuple, repeats: int) -> dict:
    """Eager milliseconds of each layer of one step (forward hooks around the modules)."""
    times, start = {}, {}

    def before(name):
        return lambda *_: start.__setitem__(name, time.perf_counter())

    def after(name):
        return lambda *_: times.__setitem__(name, times.get(name, 0.0) + time.perf_counter() - start[name])

    hooks = [h for name, m in model.named_children()
             for h in (m.register_forward_pre_hook(before(name)), m.register_forward_hook(after(name)))]
    frame, action, first, h2, c2, h3, c3 = args
    with torch.no_grad():
        total = time.perf_counter()
        for _ in range(repeats):
            model.step(frame, action, first, ((h2, c2), (h3, c3)))
        total = time.perf_counter() - total
    for h in hooks:
        h.remove()
    out = {name: 1e3 * t / repeats for name, t in times.items()}
    out["rest (activations, flow, warping, compositing)"] = 1e3 * total / repeats - sum(out.values())
    return out


def measure(cfg: VideoConfig, repeats: int, peak: float) -> dict:
    torch.manual_seed(0)
    model = VideoModel(cfg).eval()
    step, args = Step(model), inputs(model)
    flops = step_flops(step, args)
    rows, reference = {}, None
    with torch.no_grad():
        for name, run in engines(step, args).items():
            if isinstance(run, str):
                rows[name] = {"error": run}
                continue
            frame = run()
            reference = frame if reference is None else reference
            seconds = bench.best_of(run, repeats)
            rows[name] = {"ms": 1e3 * seconds, "gflops": flops / seconds / 1e9, "of_peak": flops / seconds / 1e9 / peak,
                          "max_abs_diff": float(np.abs(frame - reference).max())}
    base = rows["torch eager"]["ms"]
    for r in rows.values():
        if "ms" in r:
            r["speedup"] = base / r["ms"]
    return {"gflop_per_step": flops / 1e9, "engines": rows, "eager_parts_ms": parts(model, args, repeats)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="results/benchmarks/video_engines.json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    peak = bench.peak_gflops(repeats=args.repeats)
    sizes = {p: Session("a2_mpc", "reach", 0, p).config("video_model") for p in ("cpu", "paper")}
    results = {p: {"width": c.width, "cdna_kernels": c.cdna_kernels,
                   **measure(VideoConfig(width=c.width, cdna_kernels=c.cdna_kernels), args.repeats, peak)}
               for p, c in sizes.items()}
    best = {p: max(((k, e) for k, e in r["engines"].items() if "ms" in e), key=lambda kv: kv[1]["speedup"])
            for p, r in results.items()}
    rec = bench.write(Path(args.out), ours=best["cpu"][1]["ms"], baseline=results["cpu"]["engines"]["torch eager"]["ms"],
                      unit="ms per video-model step of 200 sequences, cpu preset's model, fastest engine against "
                           "torch eager", higher_is_better=False, peak_gflops=peak, batch=BATCH, presets=results)
    print(f"float32 peak of one thread: {peak:.0f} GFLOP/s")
    for p, r in results.items():
        print(f"{p} model (width {r['width']}, {r['cdna_kernels']} CDNA kernels), {r['gflop_per_step']:.2f} GFLOP "
              f"per step:")
        for name, e in r["engines"].items():
            if "error" in e:
                print(f"  {name:24s} {e['error']}")
                continue
            print(f"  {name:24s} {e['ms']:8.1f} ms  x{e['speedup']:.2f}  {e['gflops']:5.1f} GFLOP/s "
                  f"({e['of_peak']:.0%} of peak)  frames within {e['max_abs_diff']:.1e}")
    print(f"fastest on the cpu model: {best['cpu'][0]} (x{rec['ratio']:.2f} against eager)")


if __name__ == "__main__":
    main()
