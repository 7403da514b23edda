"""FMU state of a numerical core: an exact in-memory copy, and a safe byte format for it.

``capture``/``restore`` deep-copy the core, so every hidden float and numpy array (integrator
memory, differentiator states, NN weights, observers) comes back bit for bit. ``to_bytes``/
``from_bytes`` write the same as JSON: floats by their exact repr, arrays as raw bytes with
dtype and shape, objects by class and attributes. Decoding rebuilds only classes of this
project's packages, never arbitrary code (unlike pickle), so a hostile state blob cannot run
anything.
"""

from __future__ import annotations

import base64
import copy
import importlib
import json
from typing import Any

import numpy as np

# Inside an FMU these packages live in a bundle package (ehss/components/build.py): trust exactly
# the modules beside this one, "<bundle>.plant_fmu...", or "plant_fmu..." in the source tree.
_PREFIX = __name__[: -len("fmu_support.state")]
TRUSTED_PACKAGES = tuple(_PREFIX + p for p in ("plant_fmu", "controller_fmu", "fmu_support"))


def _trusted(module_name: str) -> bool:
    return any(module_name == p or module_name.startswith(p + ".") for p in TRUSTED_PACKAGES)


FORMAT = "ehss-state-1"


def capture(core: Any) -> Any:
    """An independent copy of the core and all its state."""
    return copy.deepcopy(core)


def restore(saved: Any) -> Any:
    """A fresh core equal to the captured one (the saved copy stays reusable)."""
    return copy.deepcopy(saved)


def _encode(value: Any) -> Any:
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, np.ndarray):
        return {
            "__nd": base64.b64encode(np.ascontiguousarray(value).tobytes()).decode("ascii"),
            "dtype": value.dtype.str,
            "shape": list(value.shape),
        }
    if isinstance(value, np.generic):
        return {"__np": base64.b64encode(value.tobytes()).decode("ascii"), "dtype": value.dtype.str}
    if isinstance(value, float):
        return {"__f": value.hex()}
    if isinstance(value, tuple):
        return {"__tuple": [_encode(v) for v in value]}
    if isinstance(value, list):
        return [_encode(v) for v in value]
    if isinstance(value, dict):
        return {"__dict": [[_encode(k), _encode(v)] for k, v in value.items()]}
    cls = type(value)
    if _trusted(cls.__module__) and hasattr(value, "__dict__"):
        return {"__obj": f"{cls.__module__}:{cls.__qualname__}", "attrs": _encode(vars(value))}
    raise TypeError(f"cannot serialize a {cls.__module__}.{cls.__qualname__} in an FMU state")


def _decode(value: Any) -> Any:
    if isinstance(value, list):
        return [_decode(v) for v in value]
    if not isinstance(value, dict):
        return value
    if "__f" in value:
        return float.fromhex(value["__f"])
    if "__nd" in value:
        raw = base64.b64decode(value["__nd"])
        return np.frombuffer(raw, dtype=np.dtype(value["dtype"])).reshape(value["shape"]).copy()
    if "__np" in value:
        return np.frombuffer(base64.b64decode(value["__np"]), dtype=np.dtype(value["dtype"]))[0]
    if "__tuple" in value:
        return tuple(_decode(v) for v in value["__tuple"])
    if "__dict" in value:
        return {_decode(k): _decode(v) for k, v in value["__dict"]}
    if "__obj" in value:
        module_name, _, qualname = value["__obj"].partition(":")
        if not _trusted(module_name):
            raise ValueError(f"FMU state names an untrusted class {value['__obj']!r}")
        cls: Any = importlib.import_module(module_name)
        for part in qualname.split("."):
            cls = getattr(cls, part)
        obj = cls.__new__(cls)
        obj.__dict__.update(_decode(value["attrs"]))
        return obj
    raise ValueError("FMU state holds an unknown record")


def missing_attributes(saved: Any, reference: Any, where: str = "") -> list[str]:
    """The attributes ``reference`` (an object built by this code) has and ``saved`` (decoded
    from bytes) lacks, as dotted paths, recursing into what both hold as objects of one class
    of this project (also inside lists and tuples of the same length): a state serialized by
    another version of a core, which would fail at its first use."""
    if isinstance(reference, (list, tuple)):
        if type(saved) is not type(reference) or len(saved) != len(reference):
            return []
        return [m for i, (s, r) in enumerate(zip(saved, reference, strict=True))
                for m in missing_attributes(s, r, f"{where}[{i}]")]  # fmt: skip
    cls = type(reference)
    if type(saved) is not cls or not (_trusted(cls.__module__) and hasattr(reference, "__dict__")):
        return []
    name = where or cls.__qualname__
    have = vars(saved)
    missing: list[str] = []
    for key, value in vars(reference).items():
        if key not in have:
            missing.append(f"{name}.{key}")
        else:
            missing += missing_attributes(have[key], value, f"{name}.{key}")
    return missing


def to_bytes(saved: Any) -> bytes:
    """The serialized FMU state."""
    return json.dumps({"format": FORMAT, "state": _encode(saved)}).encode("utf-8")


def from_bytes(data: bytes) -> Any:
    """The FMU state from ``to_bytes`` output; ValueError for anything else."""
    try:
        doc = json.loads(bytes(data).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"not a serialized FMU state of this project: {err}") from err
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError("not a serialized FMU state of this project")
    return _decode(doc["state"])
