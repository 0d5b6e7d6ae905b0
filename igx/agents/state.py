"""Checkpoint payloads that `torch.load(weights_only=True)` accepts.

Everything is turned into tensors, numbers, strings, lists and dicts: numpy arrays become tagged
tensors (their dtype kept), integers too wide for int64 (PCG64 states) become tagged strings.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

ARRAY_TAG = "__ndarray__"
BIGINT_TAG = "__bigint__"
INT64_MAX = 2**63 - 1


def encode(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return encode_array(value)
    if isinstance(value, np.generic):
        return encode(value.item())
    if isinstance(value, bool) or value is None or isinstance(value, (float, str, torch.Tensor)):
        return value
    if isinstance(value, int):
        return value if -INT64_MAX - 1 <= value <= INT64_MAX else {BIGINT_TAG: str(value)}
    if isinstance(value, dict):
        return {str(k): encode(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [encode(v) for v in value]
    raise TypeError(f"cannot checkpoint a {type(value).__name__}")


def encode_array(array: np.ndarray) -> dict:
    array = np.ascontiguousarray(array)
    stored = array.view(np.int64) if array.dtype == np.uint64 else array
    if stored.dtype == np.uint32:
        stored = stored.astype(np.int64)
    return {ARRAY_TAG: torch.from_numpy(stored.copy()), "dtype": str(array.dtype), "shape": list(array.shape)}


def decode(value: Any) -> Any:
    if isinstance(value, dict):
        if ARRAY_TAG in value:
            return decode_array(value)
        if BIGINT_TAG in value:
            return int(value[BIGINT_TAG])
        return {k: decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [decode(v) for v in value]
    return value


def decode_array(tagged: dict) -> np.ndarray:
    stored = tagged[ARRAY_TAG].numpy()
    dtype = np.dtype(tagged["dtype"])
    array = stored.view(np.uint64) if dtype == np.uint64 else stored.astype(dtype, copy=False)
    return array.reshape(tagged["shape"]).copy()
