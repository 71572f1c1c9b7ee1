"""The array namespace the task logic is written against: numpy arrays on the CPU backend, torch
tensors on a Warp device (``task.physics = "warp"``), so that the same functions compute
observations, rewards, terminations and noise on both.

Functions take the namespace from their array arguments (``ns``) and use the names numpy and torch
share (``sqrt``, ``arcsin``, ``abs``, ``square``, ``sum(axis=)``, ``stack``, ``concatenate``,
``where``, ``clip``, ``linalg.norm(axis=)``); the few operations whose spelling differs are here.
On numpy every helper is the numpy call the CPU backend made before the namespace existed, so its
results are bit-identical. Random draws go through ``Draws``: the batch's numpy generator on the
CPU backend, a torch generator on the device otherwise.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

Array = Any
"""A ``numpy.ndarray`` or a ``torch.Tensor`` (the two namespaces are not one static type)."""


def is_torch(x: Any) -> bool:
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


def ns(*xs: Any) -> Any:
    """``torch`` when any argument is a torch tensor, else ``numpy``."""
    for x in xs:
        if is_torch(x):
            return sys.modules["torch"]
    return np


def to_host(x: Any) -> Any:
    """A numpy array of ``x`` (a copy from the device for tensors; numpy arrays and scalars as they are)."""
    if is_torch(x):
        return x.detach().cpu().numpy()
    return x


def astype(x: Array, dtype: str) -> Array:
    """``x`` as ``dtype`` (``"float32"``, ``"float64"``, ``"bool"``, ``"int64"``), a new array."""
    if is_torch(x):
        return x.to(getattr(sys.modules["torch"], dtype))
    return x.astype(getattr(np, dtype))


def copy(x: Array) -> Array:
    return x.clone() if is_torch(x) else x.copy()


def minimum(x: Array, bound: float) -> Array:
    """Elementwise ``min(x, bound)`` with a scalar bound."""
    return x.clamp(max=bound) if is_torch(x) else np.minimum(bound, x)


def flatnonzero(mask: Array) -> np.ndarray:
    """Host indices ``int64[k]`` where ``mask`` is true (one copy from the device)."""
    return np.flatnonzero(to_host(mask))


def zeros_as(like: Array, shape: tuple[int, ...], dtype: str = "float64") -> Array:
    """Zeros of ``shape`` and ``dtype`` in ``like``'s namespace (and on its device)."""
    if is_torch(like):
        torch = sys.modules["torch"]
        return torch.zeros(shape, dtype=getattr(torch, dtype), device=like.device)
    return np.zeros(shape, dtype=getattr(np, dtype))


def put_rows(dst: Array, idx: np.ndarray, rows: np.ndarray) -> None:
    """``dst[idx] = rows`` with host ``idx`` and ``rows`` (one copy to the device for tensors)."""
    if is_torch(dst):
        torch = sys.modules["torch"]
        dst[torch.as_tensor(idx, device=dst.device)] = torch.as_tensor(rows, device=dst.device).to(dst.dtype)
    else:
        dst[idx] = rows


class Draws:
    """Per-step random draws (noise and pushes) in the env's namespace.

    On numpy they come from the batch's own generator (``rng``, also used for resets and
    randomisation), in the order the CPU backend always drew them. On a torch device they come from
    one ``torch.Generator`` on that device, seeded with the batch, whose state is part of a checkpoint.
    """

    def __init__(self, rng: np.random.Generator | None = None, device: Any = None, seed: int = 0, dtype: str = "float32") -> None:
        self.rng = rng
        self.device = device
        self.gen: Any = None
        self.dtype = dtype
        if device is not None:
            torch = sys.modules["torch"]
            self.gen = torch.Generator(device=device)
            self.gen.manual_seed(int(seed))

    def normal(self, std: float, shape: tuple[int, ...]) -> Array:
        if self.gen is None:
            assert self.rng is not None
            return self.rng.normal(0.0, std, shape)
        torch = sys.modules["torch"]
        return torch.randn(shape, generator=self.gen, device=self.device, dtype=getattr(torch, self.dtype)) * std

    def random(self, n: int) -> Array:
        """``U[0, 1)`` draws ``[n]``."""
        if self.gen is None:
            assert self.rng is not None
            return self.rng.random(n)
        torch = sys.modules["torch"]
        return torch.rand((n,), generator=self.gen, device=self.device, dtype=getattr(torch, self.dtype))

    def get_state(self) -> Any:
        """The torch generator's state (a host byte array), or None on numpy (the batch's rng holds it)."""
        return None if self.gen is None else self.gen.get_state().numpy().copy()

    def set_state(self, state: Any) -> None:
        if self.gen is not None:
            torch = sys.modules["torch"]
            self.gen.set_state(torch.as_tensor(np.asarray(state, dtype=np.uint8)))
