"""Several seeds' feed-forward networks as one: every parameter stacked along a leading seed axis.

A group of seeds trained in one process learns in one pass instead of one pass per seed: a linear
layer becomes one batched matrix product over the seeds, an embedding one gather, Adam one
(fused) elementwise step. The per-seed networks and optimisers stay the record of truth (they
act, are evaluated and are checkpointed as before); the stacked copies live for one
optimisation and are written back at its end.

Nothing here mixes seeds: every operation is batched over the seed axis, gradient clipping
takes each seed's own norm, and a run trained alone takes the same path with a stack of one, so
that a seed's results do not depend on what else shares its process.
"""

from __future__ import annotations

import contextlib

import torch
from torch import nn

Params = dict[str, torch.Tensor]  # parameter name -> (S, ...) tensor
FUSED_ALIGNMENT = 16  # floats in one AVX-512 vector (two AVX2 vectors)


def linear_weights(network: nn.Module) -> set[str]:
    """Names of the Linear weights: stacked as (S, in, out), so that no pass transposes them."""
    return {f"{prefix}.weight" for prefix, module in network.named_modules() if isinstance(module, nn.Linear)}


def lay_out_for_stacking(network: nn.Module) -> None:
    """Store each Linear weight of a stackable network in (in, out) memory order, its (out, in)
    shape unchanged (a transposed view): stacking it as (S, in, out), and writing it back, are then
    plain copies of memory, where a (out, in)-ordered weight needs a transposing copy a few times
    slower; Adam's moments (`zeros_like`) and the gradients (autograd gives a parameter's gradient
    its layout) follow. Only where each element lies changes, never a value: the stacked passes
    and the optimiser see exactly the numbers they did (docs/decisions.md "Passes that change no
    bit"). Called by a network's constructor, after its initialisation and before any optimiser
    holds the parameters."""
    for module in network.modules():
        if isinstance(module, nn.Linear):
            module.weight = nn.Parameter(module.weight.detach().t().contiguous().t())


def laid_out_as(tensor: torch.Tensor, parameter: torch.Tensor) -> torch.Tensor:
    """`tensor` (of `parameter`'s shape) with `parameter`'s memory layout: itself where the strides
    already agree, else a copy. The fused CPU Adam walks a parameter, its gradient and its
    moments in the parameter's memory order whatever their own strides."""
    return tensor if tensor.stride() == parameter.stride() else torch.empty_like(parameter).copy_(tensor)


def to_stacked(name: str, tensors: list[torch.Tensor], transposed: set[str]) -> torch.Tensor:
    if name in transposed:
        return torch.stack([t.detach().t() for t in tensors])
    return torch.stack([t.detach() for t in tensors])


def from_stacked(name: str, tensor: torch.Tensor, seed: int, transposed: set[str]) -> torch.Tensor:
    return tensor[seed].t() if name in transposed else tensor[seed]


def stack_parameters(networks: list[nn.Module], trainable: bool = True) -> Params:
    """Copies of the networks' parameters stacked along a new leading seed axis."""
    transposed = linear_weights(networks[0])
    named = [dict(net.named_parameters()) for net in networks]
    return {name: to_stacked(name, [n[name] for n in named], transposed).requires_grad_(trainable)
            for name in named[0]}


@torch.no_grad()
def write_back(networks: list[nn.Module], params: Params) -> None:
    transposed = linear_weights(networks[0])
    for s, net in enumerate(networks):
        for name, parameter in net.named_parameters():
            parameter.copy_(from_stacked(name, params[name], s, transposed))


def embed(params: Params, name: str, ids: torch.Tensor) -> torch.Tensor:
    """Stacked nn.Embedding: ids (S, ...) -> (S, ..., dim), each seed reading its own table.

    The tables are read as one (S * rows, dim) table with each seed's ids offset to its own rows:
    an index_select, whose backward (index_add) is twice as fast as advanced indexing's
    accumulating index_put, with the same sums in the same order.
    """
    weight = params[f"{name}.weight"]
    seeds, rows, dim = weight.shape
    offsets = (torch.arange(seeds) * rows).reshape(-1, *([1] * (ids.dim() - 1)))
    return weight.reshape(seeds * rows, dim).index_select(0, (ids + offsets).reshape(-1)).reshape(*ids.shape, dim)


def select_rows(tensor: torch.Tensor, flat_rows: torch.Tensor) -> torch.Tensor:
    """(S, M, ...) -> (S, B, ...): each seed's rows, given as flat indices s * M + row (S * B,),
    by one index_select (a few times faster than advanced indexing with a seed column)."""
    seeds, count = tensor.shape[:2]
    picked = tensor.reshape(seeds * count, *tensor.shape[2:]).index_select(0, flat_rows)
    return picked.reshape(seeds, -1, *tensor.shape[2:])


def apply(module: nn.Module, params: Params, prefix: str, x: torch.Tensor) -> torch.Tensor:
    """Run a Sequential of Linear / ReLU / Tanh layers on (S, B, in) with stacked parameters."""
    if isinstance(module, nn.Sequential):
        for index, layer in enumerate(module):
            x = apply(layer, params, f"{prefix}{index}.", x)
        return x
    if isinstance(module, nn.Linear):
        return linear(x, params[f"{prefix}weight"], params[f"{prefix}bias"])  # weight stacked as (S, in, out)
    if isinstance(module, nn.ReLU):
        return torch.relu(x)
    if isinstance(module, nn.Tanh):
        return torch.tanh(x)
    raise TypeError(f"no stacked form for {type(module).__name__}")


# PyTorch's CPU products take oneDNN's bf16 kernel only where batch * rows * in * out exceeds
# 16 ** 3 (ATen's mkldnn `checksize`), another kernel below: one that rounds differently.
BF16_KERNEL_MIN_SIZE = 16 ** 3


def kernel_width(x: torch.Tensor, weight: torch.Tensor) -> int:
    """The output columns a stacked product computes so that its kernel, hence a seed's rounding,
    is the same for every stack size, the stack of one included (a seed alone and in a group:
    tests/agents/test_together.py).

    fp32: one output column (the value head) takes another kernel for a stack of one than for
    several, so it is computed as two. bf16: a seed's own rows * in * out must exceed the size at
    which PyTorch switches to oneDNN's kernel, so that a stack of one is over it as any larger
    stack is (a value head on 4 rows, 4 * 256 * 2, is not). The extra columns are zero weights,
    computed and dropped.
    """
    rows, inputs, out = x.shape[1], weight.shape[1], weight.shape[2]
    width = out if out > 1 else 2
    if x.dtype == torch.bfloat16 or torch.is_autocast_enabled("cpu"):
        width = max(width, BF16_KERNEL_MIN_SIZE // max(rows * inputs, 1) + 1)
    return width


def linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """A stacked Linear layer, x (S, B, in) @ weight (S, in, out) + bias, computed on
    `kernel_width` columns."""
    out, width = weight.shape[-1], kernel_width(x, weight)
    if width == out:
        return torch.baddbmm(bias.unsqueeze(1), x, weight)
    wide = torch.cat([weight, weight.new_zeros(*weight.shape[:-1], width - out)], dim=-1)
    wide_bias = torch.cat([bias, bias.new_zeros(*bias.shape[:-1], width - out)], dim=-1)
    return torch.baddbmm(wide_bias.unsqueeze(1), x, wide)[..., :out]


def clip_grad_norms(grads: list[torch.Tensor], max_norm: float) -> torch.Tensor:
    """clip_grad_norm_ per seed: each seed's gradients scaled by min(1, max_norm / (its norm + 1e-6))."""
    count = grads[0].shape[0]
    # (S, tensors), each seed's gradient reduced as one contiguous row: its sum runs in the same
    # order whatever the stack size (a reduction across rows would not) and whatever the layout
    # autograd left it in (a strided row, e.g. the value head's column of `linear`,
    # reduces in another order than a contiguous one)
    per_tensor = torch.stack([torch.linalg.vector_norm(g.contiguous().reshape(count, -1), dim=1) for g in grads],
                             dim=1)
    norms = torch.linalg.vector_norm(per_tensor, dim=1)  # as clip_grad_norm_: the norm of the norms
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    # a scale of exactly 1 leaves every bit of a gradient as it is, so where no seed's norm is
    # over the bound (most minibatches) the pass that writes them all is skipped; a NaN norm's
    # NaN scale is not 1, and multiplies as clip_grad_norm_ does
    if bool((scale == 1.0).all()):
        return norms
    for g in grads:
        g.mul_(scale.reshape(count, *([1] * (g.dim() - 1))))
    return norms


def precision_context(precision: str):
    """bf16 matrix products (autocast, AMX where the CPU has it); fp32 does nothing."""
    if precision == "bf16":
        return torch.autocast("cpu", dtype=torch.bfloat16)
    return contextlib.nullcontext()


def for_acting(params: Params, network: nn.Module, precision: str) -> Params:
    """Stacked parameters for gradient-free passes under `precision`: in bf16, the Linear weights
    and biases cast to bf16 once, the values autocast would make of them on every call.

    Acting multiplies a few rows per seed, so its products are bound by reading the weights; half
    the bytes, cast once, is what makes bf16 acting faster than fp32 (autocast's per-call casts
    made it slower). Embedding tables stay fp32, as autocast leaves them.
    """
    if precision != "bf16":
        return params
    linear = {prefix for prefix, module in network.named_modules() if isinstance(module, nn.Linear)}
    return {name: value.bfloat16() if name.rsplit(".", 1)[0] in linear else value for name, value in params.items()}


class StackedAdam:
    """Adam over stacked parameters, its moments gathered from and returned to each seed's own
    `torch.optim.Adam` (so checkpoints keep the per-run format, and a run can leave the group)."""

    def __init__(self, optimizers: list[torch.optim.Optimizer], networks: list[nn.Module], params: Params):
        self.params = params
        self.transposed = linear_weights(networks[0])
        group = optimizers[0].param_groups[0]
        settings = {"lr": group["lr"], "betas": group["betas"], "eps": group["eps"]}
        unsupported = {key: group[key] for key in ("weight_decay", "amsgrad", "maximize") if group[key]}
        if unsupported:  # the direct fused step below takes Adam's defaults for these
            raise ValueError(f"StackedAdam steps Adam with its default options only, not {unsupported}")
        # The fused kernel finishes a tensor's last partial vector with scalar code that rounds
        # differently, so it only takes tensors whose per-seed size is a whole number of vectors
        # (16 floats): then no seed's elements move between vector and scalar code with the stack
        # size. The few small rest (head biases) take Adam's plain elementwise form.
        fused = {n: p for n, p in params.items() if p[0].numel() % FUSED_ALIGNMENT == 0}
        plain = {n: p for n, p in params.items() if n not in fused}
        self.fused_names, self.plain_names = list(fused), list(plain)
        self.settings = settings
        self.plain = torch.optim.Adam(list(plain.values()), foreach=False, **settings) if plain else None
        named = [dict(net.named_parameters()) for net in networks]
        # per parameter name: each seed's own Adam state, and the stacked one the step updates
        self.members = {name: [self.member_state(opt, own[name]) for opt, own in zip(optimizers, named)]
                        for name in params}
        self.states = {}
        for name, stacked in params.items():
            states = self.members[name]
            steps = {float(state["step"]) for state in states}
            if len(steps) != 1:
                raise RuntimeError(f"seeds of one group at different Adam steps for {name}: {sorted(steps)}")
            self.states[name] = {
                "step": torch.tensor(steps.pop(), dtype=torch.float32),
                "exp_avg": to_stacked(name, [state["exp_avg"] for state in states], self.transposed),
                "exp_avg_sq": to_stacked(name, [state["exp_avg_sq"] for state in states], self.transposed),
            }
            if name in plain:
                self.plain.state[stacked] = self.states[name]

    @staticmethod
    def member_state(optimizer: torch.optim.Optimizer, parameter: torch.Tensor) -> dict:
        state = optimizer.state[parameter]
        if not state:  # torch.optim.Adam's own lazy initialisation
            state.update(step=torch.tensor(0.0, dtype=torch.float32),
                         exp_avg=torch.zeros_like(parameter, memory_format=torch.preserve_format),
                         exp_avg_sq=torch.zeros_like(parameter, memory_format=torch.preserve_format))
        return state

    def step(self, grads: list[torch.Tensor | None]) -> None:
        """One Adam step of every stacked parameter that has a gradient (None: no loss term
        reached it, and, as torch.optim.Adam, its step count and moments stay as they are)."""
        by_name = dict(zip(self.params, grads))
        self.fused_step([(name, by_name[name]) for name in self.fused_names if by_name[name] is not None])
        if self.plain is not None:
            for name in self.plain_names:
                self.params[name].grad = by_name[name]
            self.plain.step()

    @torch.no_grad()
    def fused_step(self, named_grads: list[tuple[str, torch.Tensor]]) -> None:
        """torch.optim.Adam(fused=True).step's own two calls on the CPU, made directly: the same
        kernel on the same tensors (so the same bits), without the optimiser's per-step Python
        (its group and state walk cost about a fifth of the kernel's time on a 10-seed stack)."""
        if not named_grads:
            return
        states = [self.states[name] for name, _ in named_grads]
        steps = [state["step"] for state in states]
        torch._foreach_add_(steps, 1)
        beta1, beta2 = self.settings["betas"]
        # the CPU fused kernel walks memory in the parameter's order and ignores the gradient's
        # strides (a transposed gradient would be applied scrambled), so hand it contiguous:
        # test_together.py::test_stacked_adam_steps_each_seed_as_adam_even_with_transposed_gradients
        torch._fused_adam_([self.params[name] for name, _ in named_grads], [g.contiguous() for _, g in named_grads],
                           [state["exp_avg"] for state in states], [state["exp_avg_sq"] for state in states], [],
                           steps, amsgrad=False, lr=self.settings["lr"], beta1=beta1, beta2=beta2, weight_decay=0.0,
                           eps=self.settings["eps"], maximize=False, grad_scale=None, found_inf=None)

    @torch.no_grad()
    def write_back(self) -> None:
        for name, state in self.states.items():
            for s, member in enumerate(self.members[name]):
                member["step"] = state["step"].clone()
                member["exp_avg"].copy_(from_stacked(name, state["exp_avg"], s, self.transposed))
                member["exp_avg_sq"].copy_(from_stacked(name, state["exp_avg_sq"], s, self.transposed))
