"""ObjectFolder 2.0's AudioNet, reimplemented: the impact sound of an object at any vertex of its mesh.

An ``ObjectFile.pth`` holds ``AudioNet``: ``normalizer`` (``f1_min, f1_max, f2_min, f2_max, f3_min,
f3_max, xyz_min, xyz_max``), ``frequencies`` (G,) in Hz, ``dampings`` (G,) in 1/s and
``model_state_dict`` (keys may carry DataParallel's ``module.`` prefix). The file is read with
``torch.load(weights_only=True)``: an untrusted download cannot run code. Only tensors, plain
containers and numpy arrays (whose reconstruction functions are allow-listed by name) load.

The sound of a hit at ``x`` (mesh coordinates) with force ``F = (Fx, Fy, Fz)``:

1. ``u = (x - xyz_min) / (xyz_max - xyz_min)``; ``e = [u, sin(2^k u), cos(2^k u)]`` for k = 0..9
   (63 values: NeRF's log-sampled embedding, the input first, sin before cos, each on all 3 axes).
2. Three identical MLPs ``model_x``, ``model_y``, ``model_z``: ``pts_linears`` are 8 linear layers of
   256 with ReLU; after layer 4 the input is concatenated in front (``[e, h]``), so layer 5 takes
   63 + 256 values; ``output_linear`` (256 -> G) is linear. ``views_linears.0`` (256 -> 128) is in the
   file but unused. (ObjectFolder's code declares the output layer ``activation='sigmoid'``, which
   only chooses its Xavier initialisation gain: its forward pass applies no sigmoid, and neither do we.)
3. ``g_a = out_a (f{a}_max - f{a}_min) + f{a}_min`` for a = x, y, z (1, 2, 3); ``gain = Fx g_x + Fy g_y + Fz g_z``.
4. ``s(t) = sum_g gain_g exp(-|d_g| t) sin(2 pi f_g t)`` at 44.1 kHz from t = 0, divided by its peak |s|.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import DatasetError

if TYPE_CHECKING:
    import torch

SAMPLE_RATE = 44_100
EMBED_FREQUENCIES = 10
INPUTS = 3 + 3 * 2 * EMBED_FREQUENCIES  # 63
WIDTH = 256
DEPTH = 8
SKIP_AFTER = 4
NORMALIZER_KEYS = ("f1_min", "f1_max", "f2_min", "f2_max", "f3_min", "f3_max", "xyz_min", "xyz_max")
_BATCH = 4096  # vertices per forward pass
_RENDER_BLOCK = 64  # sounds synthesised at once


@dataclass
class AudioNet:
    """One object's AudioNet: the three MLPs, their de-normalisation and the modes they drive."""

    source: Path
    frequencies: np.ndarray
    dampings: np.ndarray
    gain_range: np.ndarray
    """(3, 2, G): (min, max) of the x, y, z gains of each mode (the file may give scalars)."""
    xyz_min: np.ndarray
    xyz_max: np.ndarray
    network: Any

    @property
    def modes(self) -> int:
        return len(self.frequencies)

    def gains(self, xyz: np.ndarray) -> np.ndarray:
        """(N, 3, G) gains of every mode for a unit force along x, y and z at (N, 3) mesh points."""
        import torch

        xyz = np.asarray(xyz, np.float64).reshape(-1, 3)
        u = (xyz - self.xyz_min) / (self.xyz_max - self.xyz_min)
        out = np.empty((len(u), 3, self.modes))
        with torch.inference_mode():
            for start in range(0, len(u), _BATCH):
                e = embed(torch.from_numpy(u[start:start + _BATCH]).float())
                for axis, mlp in enumerate(self.network):
                    out[start:start + _BATCH, axis] = mlp(e).double().numpy()
        lo, hi = self.gain_range[:, 0], self.gain_range[:, 1]
        return out * (hi - lo)[None] + lo[None]

    def render(self, xyz: np.ndarray, forces: np.ndarray, *, duration_s: float,
               sample_rate: int = SAMPLE_RATE) -> np.ndarray:
        """Peak-normalised impact sounds (N, L) float32 of hits at (N, 3) points with (N, 3) forces."""
        gains = self.gains(xyz)
        forces = np.asarray(forces, np.float64).reshape(-1, 3)
        if len(forces) != len(gains):
            raise ValueError(f"{len(gains)} points but {len(forces)} forces")
        combined = np.einsum("na,nag->ng", forces, gains)
        return modal_sound(combined, self.frequencies, self.dampings, duration_s=duration_s,
                           sample_rate=sample_rate)


def modal_sound(gains: np.ndarray, frequencies: np.ndarray, dampings: np.ndarray, *, duration_s: float,
                sample_rate: int = SAMPLE_RATE) -> np.ndarray:
    """``sum_g gains[n, g] exp(-|d_g| t) sin(2 pi f_g t)``, each row divided by its peak: float32 (N, L)."""
    t = np.arange(max(1, round(duration_s * sample_rate))) / sample_rate
    basis = np.exp(-np.abs(dampings)[:, None] * t) * np.sin(2 * np.pi * np.asarray(frequencies)[:, None] * t)
    out = np.empty((len(gains), len(t)), np.float32)
    for start in range(0, len(gains), _RENDER_BLOCK):
        y = np.asarray(gains[start:start + _RENDER_BLOCK], np.float64) @ basis
        peak = np.abs(y).max(axis=1, keepdims=True)
        out[start:start + _RENDER_BLOCK] = np.divide(y, peak, out=np.zeros_like(y), where=peak > 0)
    return out


def embed(u: torch.Tensor) -> torch.Tensor:
    """NeRF's positional embedding (N, 3) -> (N, 63): [u, sin(u), cos(u), sin(2u), cos(2u), ..., cos(512u)]."""
    import torch

    parts = [u]
    for k in range(EMBED_FREQUENCIES):
        parts += [torch.sin(u * 2.0 ** k), torch.cos(u * 2.0 ** k)]
    return torch.cat(parts, dim=-1)


def load_audionet(path: str | Path) -> AudioNet:
    """Read an ObjectFile.pth's AudioNet (``DatasetError`` with one clear line when it is not one)."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"checkpoint not found: {path}", "Each object folder needs its ObjectFile.pth")
    checkpoint = _safe_load(path)
    if not isinstance(checkpoint, dict) or "AudioNet" not in checkpoint:
        keys = ", ".join(map(str, checkpoint)) if isinstance(checkpoint, dict) else type(checkpoint).__name__
        raise DatasetError(f"{path}: no 'AudioNet' in the checkpoint (it holds {keys or 'nothing'})",
                           "Use ObjectFolder 2.0's ObjectFile.pth, which has AudioNet, VisionNet and TouchNet")
    audio = checkpoint["AudioNet"]
    for key in ("normalizer", "frequencies", "dampings", "model_state_dict"):
        if not isinstance(audio, dict) or key not in audio:
            raise DatasetError(f"{path}: AudioNet lacks '{key}'", "The file is not an ObjectFolder 2.0 ObjectFile")
    frequencies = _vector(audio["frequencies"], path, "frequencies")
    dampings = _vector(audio["dampings"], path, "dampings")
    if len(dampings) != len(frequencies) or not len(frequencies):
        raise DatasetError(f"{path}: AudioNet has {len(frequencies)} frequencies but {len(dampings)} dampings",
                           "The checkpoint is damaged")
    normalizer = audio["normalizer"]
    missing = [k for k in NORMALIZER_KEYS if not isinstance(normalizer, dict) or k not in normalizer]
    if missing:
        raise DatasetError(f"{path}: AudioNet normalizer lacks {', '.join(missing)}", "The checkpoint is damaged")
    values = {k: np.asarray(_numpy(normalizer[k]), np.float64) for k in NORMALIZER_KEYS}
    try:
        gain_range = np.array([[np.broadcast_to(values[f"f{a}_{end}"], frequencies.shape) for end in ("min", "max")]
                               for a in (1, 2, 3)])
        xyz = [np.broadcast_to(values[k], (3,)).copy() for k in ("xyz_min", "xyz_max")]
    except ValueError:
        shapes = ", ".join(f"{k} {values[k].shape}" for k in NORMALIZER_KEYS)
        raise DatasetError(f"{path}: AudioNet normalizer has wrong shapes ({shapes}) for {len(frequencies)} modes",
                           "The checkpoint is damaged") from None
    if np.any(xyz[1] <= xyz[0]):
        raise DatasetError(f"{path}: AudioNet normalizer has xyz_max <= xyz_min", "The checkpoint is damaged")
    state = _strip_prefix({str(k): v for k, v in audio["model_state_dict"].items()}, "module.")
    network = []
    for name in ("model_x", "model_y", "model_z"):
        mlp = _mlp_class()(len(frequencies))
        own = {k[len(name) + 1:]: v for k, v in state.items() if k.startswith(name + ".")}
        _check_shapes(own, mlp, path, name)
        mlp.load_state_dict({k: torch.as_tensor(v).float() for k, v in own.items()})
        network.append(mlp.eval())
    return AudioNet(source=path, frequencies=frequencies, dampings=dampings, gain_range=gain_range,
                    xyz_min=xyz[0], xyz_max=xyz[1], network=network)


def _safe_load(path: Path) -> Any:
    """``torch.load(weights_only=True)``, numpy arrays allowed (checkpoints saved from numpy 1 or 2)."""
    import pickle

    import torch

    try:
        with torch.serialization.safe_globals(_numpy_globals()):
            try:  # memory-mapped: only the AudioNet tensors are read, not VisionNet's and TouchNet's
                return torch.load(path, map_location="cpu", weights_only=True, mmap=True)
            except RuntimeError as exc:
                if "mmap" not in str(exc):
                    raise
                return torch.load(path, map_location="cpu", weights_only=True)  # a pre-1.6 (non-zip) file
    except pickle.UnpicklingError as exc:
        reason = str(exc).split("WeightsUnpickler error:")[-1].strip().splitlines()[0]
        if "global" in reason.lower():  # a class or function outside the allow-list: code could run
            raise DatasetError(f"{path}: refused to load: {reason}", "The file holds objects other than "
                               "tensors and arrays; it is not an ObjectFile") from exc
        raise DatasetError(f"{path}: not a readable torch checkpoint ({reason})", "Download it again") from exc
    except Exception as exc:  # noqa: BLE001 - torch's readers raise anything from EOFError to IndexError on a damaged file
        detail = (str(exc).splitlines() or [""])[0]
        raise DatasetError(f"{path}: not a readable torch checkpoint ({type(exc).__name__}: {detail})",
                           "Download it again") from exc


def _numpy_globals() -> list:
    """numpy's array and scalar reconstruction under both its 1.x (``numpy.core``) and 2.x names."""
    import numpy.dtypes as np_dtypes
    from numpy._core import multiarray

    allowed: list = [np.ndarray, np.dtype]
    for name in ("_reconstruct", "scalar"):
        fn = getattr(multiarray, name)
        allowed += [fn, (fn, f"numpy.core.multiarray.{name}")]
    allowed += [getattr(np_dtypes, n) for n in dir(np_dtypes) if n.endswith("DType")]
    return allowed


def _numpy(value: Any) -> Any:
    return value.detach().cpu().numpy() if hasattr(value, "detach") else value


def _vector(value: Any, path: Path, name: str) -> np.ndarray:
    array = np.asarray(_numpy(value), np.float64)
    if array.ndim != 1 or not np.all(np.isfinite(array)):
        raise DatasetError(f"{path}: AudioNet {name} must be a finite vector, got shape {array.shape}",
                           "The checkpoint is damaged")
    return array


def _strip_prefix(state: dict[str, Any], prefix: str) -> dict[str, Any]:
    """ObjectFolder's ``strip_prefix_if_present``: remove ``prefix`` when every key carries it."""
    if state and all(k.startswith(prefix) for k in state):
        return {k[len(prefix):]: v for k, v in state.items()}
    return state


def _check_shapes(own: dict[str, Any], mlp: torch.nn.Module, path: Path, name: str) -> None:
    expected = {k: tuple(v.shape) for k, v in mlp.state_dict().items()}
    missing = sorted(set(expected) - set(own))
    if missing:
        raise DatasetError(f"{path}: AudioNet has no {name}.{missing[0]}"
                           + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""),
                           "The checkpoint is not ObjectFolder 2.0's AudioNet")
    for key, shape in expected.items():
        got = tuple(np.shape(_numpy(own[key])))
        if got != shape:
            raise DatasetError(f"{path}: AudioNet tensor {name}.{key} has shape {got}, expected {shape} "
                               f"(8 x 256 layers, 63 inputs, {expected['output_linear.bias'][0]} modes)",
                               "The checkpoint is not ObjectFolder 2.0's AudioNet")


@lru_cache(maxsize=1)
def _mlp_class() -> type:
    """The MLP class (built on first use: torch is imported lazily)."""
    import torch

    class NeRFMlp(torch.nn.Module):
        """``pts_linears`` (8 x 256, skip after layer 4), unused ``views_linears``, linear ``output_linear``."""

        def __init__(self, outputs: int) -> None:
            super().__init__()
            self.pts_linears = torch.nn.ModuleList(
                [torch.nn.Linear(INPUTS, WIDTH)]
                + [torch.nn.Linear(WIDTH + (INPUTS if i == SKIP_AFTER + 1 else 0), WIDTH) for i in range(1, DEPTH)])
            self.views_linears = torch.nn.ModuleList([torch.nn.Linear(WIDTH, WIDTH // 2)])
            self.output_linear = torch.nn.Linear(WIDTH, outputs)

        def forward(self, e: torch.Tensor) -> torch.Tensor:
            h = e
            for i, layer in enumerate(self.pts_linears):
                h = torch.relu(layer(h))
                if i == SKIP_AFTER:
                    h = torch.cat([e, h], dim=-1)
            return self.output_linear(h)

    return NeRFMlp
