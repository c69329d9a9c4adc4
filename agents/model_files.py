"""Reading a model directory's files as data: nothing is unpickled, every value is checked.

The ``ppo:`` and ``learned:`` model directories hold JSON (sizes, configs), ``.npz`` arrays
(normalization statistics, read with ``allow_pickle=False``) and torch ``state_dict`` files
(read with ``torch.load(weights_only=True)``, which builds tensors and refuses any other
object).  Every reader here raises a ``ValueError`` that names the file, the field and what was
expected; sizes are checked against :data:`MAX_PARAMETERS` *before* anything is allocated (a
network is first built on torch's ``meta`` device, which allocates nothing, and counted).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

__all__ = ["MAX_PARAMETERS", "MAX_JSON_BYTES", "MAX_WIDTH", "read_json", "read_config",
           "int_field", "int_list_field", "float_field", "bool_field", "choice_field",
           "read_arrays", "count_parameters", "check_budget", "read_state_dict", "check_keys"]

#: The largest network a model directory may describe (float32 parameters: 256 MiB).
MAX_PARAMETERS = 2 ** 26
#: The largest JSON file read (configs and network sizes are a few kB).
MAX_JSON_BYTES = 2 ** 20
#: The largest layer width or channel count accepted in a network description.
MAX_WIDTH = 2 ** 16


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def read_json(path: Path) -> dict:
    """The JSON object in ``path`` (at most :data:`MAX_JSON_BYTES`; ``NaN``/``Infinity``
    refused)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: missing (expected a JSON file)")
    size = path.stat().st_size
    if size > MAX_JSON_BYTES:
        raise ValueError(f"{path}: {size} bytes, expected at most {MAX_JSON_BYTES} (JSON)")
    try:
        data = json.loads(path.read_bytes().decode("utf-8"), parse_constant=_refuse_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from err
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def read_config(path: Path):
    """The :class:`~hazard_search_env.core.config.HazardSearchConfig` in ``path``."""
    from hazard_search_env.core.config import HazardSearchConfig

    data = read_json(path)
    try:
        return HazardSearchConfig.from_dict(data)
    except (ValueError, TypeError, KeyError, OverflowError) as err:
        raise ValueError(f"{path}: not a valid env config ({err})") from err


def check_keys(data: Mapping, path: Path, required: set[str], optional: set[str] = frozenset()
               ) -> None:
    """``data`` has every key of ``required`` and nothing outside ``required | optional``."""
    missing = sorted(required - set(data))
    if missing:
        raise ValueError(f"{path}: missing field(s) {missing}")
    unknown = sorted(set(data) - required - set(optional))
    if unknown:
        raise ValueError(f"{path}: unknown field(s) {unknown}; expected {sorted(required)}")


def int_field(data: Mapping, key: str, path: Path, lo: int = 1, hi: int = MAX_WIDTH) -> int:
    """``data[key]``, an integer in ``[lo, hi]`` (a bool or a float is refused)."""
    v = data.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ValueError(f"{path}: field {key!r} must be an integer in [{lo}, {hi}], got {v!r}")
    return v


def int_list_field(data: Mapping, key: str, path: Path, max_len: int = 16,
                   hi: int = MAX_WIDTH) -> list[int]:
    """``data[key]``, a list of 1 to ``max_len`` integers in ``[1, hi]``."""
    v = data.get(key)
    if (not isinstance(v, list) or not 1 <= len(v) <= max_len
            or any(isinstance(x, bool) or not isinstance(x, int) or not 1 <= x <= hi for x in v)):
        raise ValueError(f"{path}: field {key!r} must be a list of 1 to {max_len} integers in "
                         f"[1, {hi}], got {v!r}")
    return list(v)


def float_field(data: Mapping, key: str, path: Path, lo: float = -math.inf, hi: float = math.inf,
                lo_open: bool = False) -> float:
    """``data[key]``, a finite number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    v = data.get(key)
    ok = isinstance(v, int | float) and not isinstance(v, bool)
    if ok:
        try:
            f = float(v)
        except OverflowError:
            ok = False
        else:
            ok = math.isfinite(f) and (f > lo if lo_open else f >= lo) and f <= hi
    if not ok:
        lo_b = "(" if lo_open else "["
        raise ValueError(f"{path}: field {key!r} must be a finite number in {lo_b}{lo}, {hi}], "
                         f"got {v!r}")
    return f


def bool_field(data: Mapping, key: str, path: Path) -> bool:
    v = data.get(key)
    if not isinstance(v, bool):
        raise ValueError(f"{path}: field {key!r} must be true or false, got {v!r}")
    return v


def choice_field(data: Mapping, key: str, path: Path, choices) -> str:
    v = data.get(key)
    if not isinstance(v, str) or v not in choices:
        raise ValueError(f"{path}: field {key!r} must be one of {sorted(choices)}, got {v!r}")
    return v


def read_arrays(path: Path, shapes: Mapping[str, tuple[int, ...]],
                positive: tuple[str, ...] = (), nonnegative: tuple[str, ...] = ()
                ) -> dict[str, np.ndarray]:
    """The arrays ``shapes`` names from the ``.npz`` file ``path``, as float64: exactly those
    keys, of those shapes, numeric, finite; ``positive`` ones ``> 0``, ``nonnegative`` ones
    ``>= 0``.  Object arrays (which would be unpickled) are refused."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: missing (expected an .npz file with {sorted(shapes)})")
    budget = 8 * sum(int(np.prod(s)) for s in shapes.values()) + 2 ** 16
    if path.stat().st_size > 4 * budget:
        raise ValueError(f"{path}: {path.stat().st_size} bytes, expected at most {4 * budget}")
    out = {}
    try:
        with np.load(path, allow_pickle=False) as z:
            keys = set(z.files)
            check_keys({k: None for k in keys}, path, set(shapes))
            for key, shape in shapes.items():
                a = z[key]
                if a.dtype.kind not in "fiu" or a.dtype.itemsize > 8:
                    raise ValueError(f"{path}: field {key!r} must be a real array, got dtype "
                                     f"{a.dtype}")
                if a.shape != tuple(shape):
                    raise ValueError(f"{path}: field {key!r} must have shape {tuple(shape)}, got "
                                     f"{a.shape}")
                out[key] = a.astype(np.float64)
    except ValueError as err:
        if str(err).startswith(str(path)):
            raise
        raise ValueError(f"{path}: not a readable .npz of plain arrays ({err})") from err
    except Exception as err:  # zipfile.BadZipFile, EOFError, OSError, ...
        raise ValueError(f"{path}: not a readable .npz of plain arrays ({type(err).__name__}: "
                         f"{err})") from err
    for key, a in out.items():
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{path}: field {key!r} must be finite, got "
                             f"{int(np.sum(~np.isfinite(a)))} non-finite value(s)")
        if key in positive and not np.all(a > 0):
            raise ValueError(f"{path}: field {key!r} must be > 0 everywhere, got min {a.min()}")
        if key in nonnegative and not np.all(a >= 0):
            raise ValueError(f"{path}: field {key!r} must be >= 0 everywhere, got min {a.min()}")
    return out


def count_parameters(build: Callable[[], object], path: Path) -> dict[str, tuple[int, ...]]:
    """Build a module with ``build()`` on torch's ``meta`` device (nothing is allocated), refuse
    it when it has more than :data:`MAX_PARAMETERS` parameters, and return the shapes of its
    ``state_dict``.  ``path`` names the file that described it."""
    import torch

    with torch.device("meta"):
        module = build()
    shapes = {k: tuple(v.shape) for k, v in module.state_dict().items()}
    check_budget(sum(int(np.prod(s)) for s in shapes.values()), path)
    return shapes


def check_budget(n: int, path: Path) -> None:
    """Refuse a description of ``n`` parameters beyond :data:`MAX_PARAMETERS`."""
    if n > MAX_PARAMETERS:
        raise ValueError(f"{path}: describes a network of {n} parameters, expected at most "
                         f"{MAX_PARAMETERS} (the memory budget)")


def read_state_dict(path: Path, shapes: Mapping[str, tuple[int, ...]],
                    described_by: Path | None = None) -> dict:
    """The ``state_dict`` in ``path``, read with ``weights_only=True``: exactly the keys of
    ``shapes`` (the network ``described_by`` a file describes), float32 tensors of those
    shapes, finite."""
    import torch

    path = Path(path)
    per = f" (the network {described_by} describes)" if described_by is not None else ""
    if not path.is_file():
        raise ValueError(f"{path}: missing (expected a torch state_dict)")
    limit = 4 * sum(int(np.prod(s)) for s in shapes.values()) * 2 + 2 ** 20
    if path.stat().st_size > limit:
        raise ValueError(f"{path}: {path.stat().st_size} bytes, expected at most {limit} for "
                         "the network its description names")
    try:
        sd = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # UnpicklingError (a refused object), RuntimeError, EOFError, ...
        raise ValueError(f"{path}: not a readable torch state_dict of tensors "
                         f"({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''})"
                         ) from err
    if not isinstance(sd, Mapping):
        raise ValueError(f"{path}: expected a state_dict (a mapping of tensors), got "
                         f"{type(sd).__name__}")
    try:
        check_keys(sd, path, set(shapes))
    except ValueError as err:
        raise ValueError(f"{err}{per}") from None
    for key, shape in shapes.items():
        t = sd[key]
        if not isinstance(t, torch.Tensor) or t.dtype != torch.float32:
            what = t.dtype if isinstance(t, torch.Tensor) else type(t).__name__
            raise ValueError(f"{path}: field {key!r} must be a float32 tensor, got {what}")
        if tuple(t.shape) != tuple(shape):
            raise ValueError(f"{path}: field {key!r} must have shape {tuple(shape)}{per}, got "
                             f"{tuple(t.shape)}")
        if not bool(torch.isfinite(t).all()):
            raise ValueError(f"{path}: field {key!r} must be finite")
    return dict(sd)
