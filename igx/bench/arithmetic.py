"""The arithmetic an update does, and the most this core could do of it: a ceiling on frames/s.

Counted, not estimated: one real update of the measured configuration runs under torch's
`FlopCounterMode`, which books every matrix product and convolution, forward and backward, that
the update dispatches (acting, value passes, minibatch epochs, peer passes). oneDNN's packed
products (the sequence LSTM's recurrent product, `igx.agents.sequence_lstm`) are not in torch's
table; they are booked here by their shapes (2 x rows x inputs x outputs). Elementwise work
(activations, Adam, the losses) is not counted: it is memory traffic, not arithmetic.

The core's peak is measured in the same process: the best rate of square matrix products, the
kernel a convolution or an LSTM can at best run at. Frames/s can then be no more than
peak / FLOP a frame (learning alone), and, where the environment steps on the same core, no more
than 1 / (1 / that + 1 / env steps a second). A measured speed far below that ceiling leaves
room for levers; one near it leaves only less arithmetic (fewer or smaller products: another
algorithm or network) or faster units (bf16 on a CPU with AMX).
"""

from __future__ import annotations

import math

import torch

PEAK_SIZE = 512  # square products of this side: past the sizes where MKL's rate still climbs
PEAK_REPEATS = 60
DTYPES = {"fp32": torch.float32, "bf16": torch.bfloat16}


def packed_product_flops(x_shape, *args, out_shape=None, **kwargs) -> int:
    """oneDNN's `_linear_pointwise` (x (..., in) @ packed weight): 2 x rows x in x out."""
    return 2 * math.prod(x_shape) * out_shape[-1]


def custom_formulas() -> dict:
    """The products torch's flop counter does not know, where this torch has them."""
    mkldnn = getattr(torch.ops, "mkldnn", None)
    op = getattr(mkldnn, "_linear_pointwise", None) if mkldnn is not None else None
    # keyed by the operator (its overload packet): the counter looks a dispatched op up by that
    return {op: packed_product_flops} if op is not None else {}


def count_update(step) -> dict:
    """The FLOPs of one call of `step` (an update; it returns the frames it consumed), by op."""
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False, custom_mapping=custom_formulas()) as counter:
        frames = step()
    by_op = {str(op).removeprefix("aten.").removeprefix("mkldnn."): int(n)
             for op, n in counter.get_flop_counts()["Global"].items()}
    total = sum(by_op.values())
    return {"frames": int(frames), "flops": total, "mflop_per_frame": total / max(frames, 1) / 1e6, "by_op": by_op}


def gemm_peak_gflops(dtype: torch.dtype = torch.float32, size: int = PEAK_SIZE, repeats: int = PEAK_REPEATS) -> float:
    """This core's best rate of (size x size) @ (size x size) products, GFLOP/s (its fastest of
    `repeats` calls, after the warm-up call that pays for packing buffers and lazy set-up)."""
    from igx.bench.timing import timed_calls

    a = torch.randn(size, size).to(dtype)
    b = torch.randn(size, size).to(dtype)
    out = torch.empty(size, size, dtype=dtype)
    return 2 * size ** 3 / min(timed_calls(lambda: torch.mm(a, b, out=out), repeats)) / 1e9


def measure_arithmetic(algo: str, seeds: int, env_id: str, precisions: tuple[str, ...] = ("fp32",)) -> dict:
    """FLOPs a frame of one update of `seeds` trainers of `algo` on `env_id` (the paper's
    configuration, a fresh network, fp32: the count is the same in bf16), and this core's product
    peak in each of `precisions`."""
    from igx.bench.training import build_trainers, lockstep_update

    trainers = build_trainers(algo, seeds, "fp32", env_id)
    try:
        counted = count_update(lambda: lockstep_update(trainers))
    finally:
        for trainer in trainers:
            trainer.close()  # ViZDoom engines are child processes
    return {"algo": algo, "seeds": seeds, "env_id": env_id, **counted, "gemm_peak_size": PEAK_SIZE,
            "gemm_peak_gflops": {precision: gemm_peak_gflops(DTYPES[precision]) for precision in precisions}}


def ceiling(mflop_per_frame: float, peak_gflops: float, measured_fps: float,
            env_steps_per_s: float | None = None) -> dict:
    """What the counted arithmetic allows on this core beside what was measured: the ceiling on
    frames/s from the product peak (with the env's own stepping on the same core, where given:
    a frame is one env step), the rate the measured speed does the arithmetic at, and its share
    of the peak."""
    flop_per_frame = mflop_per_frame * 1e6
    learning = peak_gflops * 1e9 / flop_per_frame
    out = {
        "mflop_per_frame": mflop_per_frame,
        "gemm_peak_gflops": peak_gflops,
        "ceiling_fps_learning": learning,
        "measured_fps": measured_fps,
        "achieved_gflops": measured_fps * flop_per_frame / 1e9,
        "share_of_peak": measured_fps / learning,
    }
    if env_steps_per_s:
        out["env_steps_per_s"] = env_steps_per_s
        out["ceiling_fps_with_env"] = 1.0 / (1.0 / learning + 1.0 / env_steps_per_s)
    return out
