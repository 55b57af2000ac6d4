"""Checkpoint files: tensors and plain data only, loaded with ``torch.load(weights_only=True)``.

A checkpoint is a dict of tensors, numbers, strings, lists, tuples and dicts (state dicts, the
config as a dict, generator states), so loading one never runs code: ``weights_only=True``
refuses any other Python object, and a file holding one is refused with a one-line
:class:`CheckpointError` naming it.

The training environment is the one part that is a live object graph (vector envs, worlds,
scenarios, generators). :func:`env_to_plain` walks it into tagged plain data (arrays become
tensors, objects become ``(class name, fields)``) and :func:`env_from_plain` rebuilds it, but
only from classes of the simulator, ``uavfleet.core`` and the training env module, without
calling any constructor, and only when the result is of the type the trainer expects.

Version 1 checkpoints (before this module) stored the environment as a pickle. Their tensors and
counters load as before (export, ``init_from``, ``--resume``); their environment pickle is never
unpickled, so a resumed run goes on with fresh episodes and says so.

What a trainer's checkpoint holds, and how a trainer is rebuilt from one, is here too, one function
each way: :func:`save_trainer` and :func:`resume_trainer`; :func:`load_init` starts a run from
another run's networks (``init_from``) and :func:`nets_from_checkpoint` rebuilds the networks
alone (``uavfleet export``).
"""

from __future__ import annotations

import importlib
import io
import logging
import pickle
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from uavfleet.core.atomic import atomic_write_bytes
from uavfleet.core.errors import UavfleetError
from uavfleet.train.config import TrainConfig, from_dict

if TYPE_CHECKING:
    from uavfleet.train.agents import MultiAgentNets
    from uavfleet.train.ppo import Trainer

log = logging.getLogger(__name__)

CHECKPOINT_NAME = "checkpoint.pt"
IMITATION_CHECKPOINT = "imitation.pt"
CHECKPOINT_VERSION = 2
#: Versions this module reads (1: the environment is a pickle, which is never loaded).
READABLE_VERSIONS = (1, 2)
#: Modules whose classes an environment may be rebuilt from.
_ENV_MODULES = ("sim.", "uavfleet.core.", "uavfleet.train.envs.")
_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")


class CheckpointError(UavfleetError):
    """A checkpoint file that is missing, refused or of an unknown version."""


class TrainError(UavfleetError):
    """A training run that cannot start or resume (bad checkpoint, mismatched config)."""


# ---------------------------------------------------------------------------------- files


def save_checkpoint_file(path: str | Path, state: dict[str, Any]) -> None:
    """Write ``state`` (tensors and plain data) to ``path`` atomically: temp file, fsync,
    rename, so a crash leaves the old checkpoint or the new one, never half of one."""
    path = Path(path)
    buf = io.BytesIO()
    torch.save({**state, "version": CHECKPOINT_VERSION}, buf)
    atomic_write_bytes(path, buf.getvalue())


def load_checkpoint_file(path: str | Path) -> dict[str, Any]:
    """The state dict of a checkpoint; :class:`CheckpointError` for anything that is not one."""
    path = Path(path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise CheckpointError(f"no checkpoint at {path}") from None
    except IsADirectoryError:
        raise CheckpointError(f"{path} is a folder, not a checkpoint file") from None
    except pickle.UnpicklingError:
        # torch's own message is a page long; what matters is that nothing was run.
        raise CheckpointError(
            f"{path} refused: it holds Python objects other than tensors and plain data "
            "(a crafted file, or not a uavfleet checkpoint); nothing in it was run"
        ) from None
    except Exception as exc:
        first = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise CheckpointError(f"{path} is not a uavfleet checkpoint ({first})") from None
    version = state.get("version") if isinstance(state, dict) else None
    if version not in READABLE_VERSIONS:
        raise CheckpointError(
            f"{path} is not a uavfleet checkpoint of a version this uavfleet reads "
            f"(found {version!r}, reads {', '.join(map(str, READABLE_VERSIONS))})"
        )
    checked: dict[str, Any] = state
    return checked


# ---------------------------------------------------------------------------------- a trainer


def save_trainer(trainer: Trainer, path: str | Path, wall_time_s: float) -> None:
    """Everything :func:`resume_trainer` needs to go on exactly where ``trainer`` stands."""
    state = {
        "config": trainer.cfg.to_dict(),
        "update": trainer.update,
        "global_step": trainer.global_step,
        "imitated": trainer.imitated,
        "wall_time_s": wall_time_s,
        "init_steps": trainer.init_steps,
        "init_wall_s": trainer.init_wall_s,
        "nets": trainer.nets.state_dict(),
        "optimizer": trainer.optimizer.state_dict(),
        "np_rng": trainer.rng.bit_generator.state,
        "torch_gen": trainer.gen.get_state(),
        "env": _checkpoint_env(trainer.env),
        "next_obs": trainer.next_obs,
        "next_masks": trainer.next_masks,
        "next_state": trainer.next_state,
        "command": trainer.command,
    }
    save_checkpoint_file(path, state)


def resume_trainer(trainer: Trainer, path: str | Path) -> None:
    """Put ``trainer`` (built from the same config; only ``total_steps`` may differ) back where
    the checkpoint at ``path`` left its run: networks, optimizer, generators, counters and, when
    they still load, the environments and their current observations."""
    path = Path(path)
    state = load_checkpoint_file(path)
    saved, mine = from_dict(state["config"]).to_dict(), trainer.cfg.to_dict()
    diff = sorted(k for k, v in saved.items() if k != "total_steps" and v != mine[k])
    if diff:
        raise TrainError(
            f"{path} was trained with a different config ({', '.join(diff)}); "
            "resume with the same settings or start a new --out directory"
        )
    trainer.nets.load_state_dict(state["nets"])
    trainer.optimizer.load_state_dict(state["optimizer"])
    trainer.rng.bit_generator.state = state["np_rng"]
    trainer.gen.set_state(state["torch_gen"])
    trainer.update = int(state["update"])
    trainer.global_step = int(state["global_step"])
    trainer.imitated = bool(state.get("imitated", False))
    trainer.wall_time_prev = float(state["wall_time_s"])
    env = _restore_env(state, type(trainer.env), path)
    if env is None:
        trainer.reset_env(trainer.cfg.seed + trainer.update)
        return
    trainer.env = env
    trainer.buffer = trainer.allocate_buffer()  # an older run's env may observe in float32
    trainer.next_obs, trainer.next_masks = state["next_obs"], state["next_masks"]
    trainer.next_state = state["next_state"]


def load_init(nets: MultiAgentNets, source: str) -> tuple[int, float, str]:
    """Load the networks of the checkpoint (or run folder) ``source`` into ``nets`` (not its
    optimizer, counters or episodes); returns its env steps, wall time and command."""
    path = Path(source)
    if path.is_dir():
        path = path / CHECKPOINT_NAME
    try:
        state = load_checkpoint_file(path)
    except CheckpointError as exc:
        raise TrainError(f"init_from = {source!r}: {exc}") from None
    theirs = state["nets"]
    own = nets.state_dict()
    actors_only = set(theirs) != set(own) and _shapes(_actors(theirs)) == _shapes(_actors(own))
    try:
        if actors_only:
            # The same actors with another value layout (a shared trunk's value head, a
            # separate critic): the actors load, and each critic starts from its actor.
            nets.load_state_dict(_actors(theirs), strict=False)
            copied = nets.critics_from_actors()
            log.info("init_from %s: actors loaded; critics %s", source, copied)
        else:
            nets.load_state_dict(theirs)
    except RuntimeError as exc:
        first = str(exc).splitlines()[1:2] or [str(exc)]
        raise TrainError(
            f"init_from = {source!r}: its networks do not fit this config ({first[0].strip()})"
        ) from None
    return int(state["global_step"]), float(state["wall_time_s"]), str(state.get("command") or "")


def _actors(state: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in state.items() if k.startswith("actors.")}


def _shapes(state: dict[str, Any]) -> dict[str, tuple[int, ...]]:
    return {k: tuple(v.shape) for k, v in state.items()}


def nets_from_checkpoint(path: str | Path) -> tuple[MultiAgentNets, TrainConfig, dict[str, Any]]:
    """Rebuild the networks of a checkpoint (for ``uavfleet export``)."""
    from uavfleet.train.agents import MultiAgentNets

    state = load_checkpoint_file(path)
    cfg = from_dict(state["config"])
    obs_shape = tuple(int(x) for x in state["next_obs"].shape[-3:])
    st = state["next_state"]
    state_shape = None if st is None else tuple(int(x) for x in st.shape[-3:])
    nets = MultiAgentNets(cfg, obs_shape, state_shape)  # type: ignore[arg-type]
    nets.load_state_dict(state["nets"])
    return nets, cfg, state


def _checkpoint_env(env: Any) -> Any:
    try:
        return env_to_plain(env)
    except TypeError as exc:  # an env with parts a checkpoint cannot hold: resume resets it
        log.warning("environment state not checkpointed (%s); resume will reset episodes", exc)
        return None


def _restore_env(state: dict[str, Any], expect: type, path: Path) -> Any | None:
    """The checkpointed environment, or None when there is none or it no longer fits (a
    checkpoint from before a change to the simulator's classes, or a version 1 checkpoint whose
    environment is a pickle, never loaded): the run then goes on with freshly seeded episodes,
    so the resume is no longer exact, but nothing learned is lost."""
    tree = state.get("env")
    if tree is None:
        return None
    if state["version"] == 1:
        log.warning(
            "%s is a version 1 checkpoint: its environment is a pickle, which is not loaded "
            "(it could run code); resuming on fresh episodes",
            path,
        )
        return None
    try:
        return env_from_plain(tree, expect)
    except ValueError as exc:
        log.warning("checkpointed environment not restored (%s); resuming on fresh episodes", exc)
        return None


# ---------------------------------------------------------------------------------- the env


def env_to_plain(env: Any) -> Any:
    """``env`` as tagged plain data for a checkpoint; TypeError for a part it cannot hold."""
    return _Encoder().encode(env)


def env_from_plain(tree: Any, expect: type) -> Any:
    """The environment :func:`env_to_plain` gave; ValueError unless the tree is well formed,
    names allowed classes only, and rebuilds an ``expect``."""
    try:
        env = _Decoder().decode(tree)
    except (TypeError, IndexError, KeyError, AttributeError, ImportError, RuntimeError) as exc:
        raise ValueError(f"malformed environment state ({exc})") from None
    if type(env) is not expect:
        raise ValueError(f"the checkpoint holds a {type(env).__name__}, not a {expect.__name__}")
    return env


def _class_name(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _fields(obj: Any) -> dict[str, Any]:
    if hasattr(obj, "__dict__"):
        # A class that says what its state is (World leaves out its compiled generator list
        # and the observations it rebuilds) is taken at its word, as pickle would.
        if "__getstate__" in vars(type(obj)):
            state = obj.__getstate__()
            if isinstance(state, dict):
                return dict(state)
        return dict(vars(obj))
    slots = [s for c in type(obj).__mro__ for s in getattr(c, "__slots__", ())]
    return {s: getattr(obj, s) for s in slots if hasattr(obj, s)}


class _Encoder:
    """Each node is a tuple ``(tag, ...)``; objects met twice become ``("ref", index)``, so
    shared generators and arrays stay shared."""

    def __init__(self) -> None:
        self._memo: dict[int, int] = {}
        self._keep: list[Any] = []  # keeps ids unique while encoding

    def encode(self, obj: Any) -> Any:
        if obj is None or isinstance(obj, bool | int | float | str):
            return ("v", obj)
        if id(obj) in self._memo:
            return ("ref", self._memo[id(obj)])
        index = len(self._memo)
        self._memo[id(obj)] = index
        self._keep.append(obj)
        return ("def", index, self._node(obj))

    def _node(self, obj: Any) -> Any:
        if isinstance(obj, np.ndarray | np.generic):
            return (
                "array",
                torch.from_numpy(np.array(obj, copy=True)),
                isinstance(obj, np.generic),
            )
        if isinstance(obj, np.dtype):
            return ("dtype", obj.str)
        if isinstance(obj, np.random.Generator):
            return ("rng", type(obj.bit_generator).__name__, self.encode(obj.bit_generator.state))
        if type(obj) in (list, tuple):
            return (type(obj).__name__, [self.encode(x) for x in obj])
        if isinstance(obj, tuple) and hasattr(type(obj), "_fields"):  # a NamedTuple (Cell)
            return ("ntuple", _class_name(type(obj)), [self.encode(x) for x in obj])
        if isinstance(obj, dict):
            return ("dict", [(self.encode(k), self.encode(v)) for k, v in obj.items()])
        if isinstance(obj, Enum):
            return ("enum", _class_name(type(obj)), obj.value)
        cls = type(obj)
        if not f"{cls.__module__}.".startswith(_ENV_MODULES):
            raise TypeError(f"a {_class_name(cls)} cannot go into a checkpoint")
        return ("obj", _class_name(cls), {k: self.encode(v) for k, v in _fields(obj).items()})


class _Decoder:
    def __init__(self) -> None:
        self._memo: dict[int, Any] = {}

    def decode(self, node: Any) -> Any:
        tag = _tag(node)
        if tag == "v":
            value = node[1]
            if value is not None and not isinstance(value, bool | int | float | str):
                raise ValueError(f"bad plain value {type(value).__name__}")
            return value
        if tag == "ref":
            if node[1] not in self._memo:
                raise ValueError(f"reference {node[1]!r} before its definition")
            return self._memo[node[1]]
        if tag != "def" or len(node) != 3:
            raise ValueError(f"bad node tag {tag!r}")
        return self._define(node[1], node[2])

    def _define(self, index: Any, body: Any) -> Any:
        tag = _tag(body)
        if tag == "array":
            array = body[1].numpy().copy()
            out: Any = array[()] if body[2] else array
        elif tag == "dtype":
            out = np.dtype(str(body[1]))
        elif tag == "rng":
            if body[1] not in _BIT_GENERATORS:
                raise ValueError(f"unknown bit generator {body[1]!r}")
            out = np.random.Generator(getattr(np.random, body[1])())
            out.bit_generator.state = self.decode(body[2])
        elif tag in ("list", "tuple"):
            items = [self.decode(x) for x in body[1]]
            out = items if tag == "list" else tuple(items)
        elif tag == "dict":
            out = {}
            self._memo[index] = out
            for k, v in body[1]:
                out[self.decode(k)] = self.decode(v)
        elif tag == "ntuple":  # only a NamedTuple's or an Enum's own constructor ever runs
            cls = _allowed_class(body[1])
            if not (issubclass(cls, tuple) and hasattr(cls, "_fields")):
                raise ValueError(f"{body[1]!r} is not a NamedTuple")
            out = cls(*[self.decode(x) for x in body[2]])
        elif tag == "enum":
            cls = _allowed_class(body[1])
            if not issubclass(cls, Enum):
                raise ValueError(f"{body[1]!r} is not an Enum")
            out = cls(body[2])
        elif tag == "obj":
            cls = _allowed_class(body[1])
            out = object.__new__(cls)  # no constructor runs: the fields are set as they were
            self._memo[index] = out
            fields = {str(k): self.decode(v) for k, v in body[2].items()}
            if hasattr(out, "__dict__") and "__setstate__" in vars(cls):
                out.__setstate__(fields)  # e.g. World re-links its views (slotted classes'
                # generated __setstate__ wants a tuple, and their fields are set below)
            else:
                for k, v in fields.items():
                    object.__setattr__(out, k, v)
        else:
            raise ValueError(f"bad node tag {tag!r}")
        self._memo[index] = out
        return out


def _tag(node: Any) -> Any:
    if not isinstance(node, tuple) or not node:
        raise ValueError("malformed environment state")
    return node[0]


def _allowed_class(name: Any) -> type:
    module, _, qualname = str(name).partition(":")
    if not f"{module}.".startswith(_ENV_MODULES) or not qualname or "<" in qualname:
        raise ValueError(f"class {name!r} is not one an environment is made of")
    obj: Any = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    if not isinstance(obj, type) or issubclass(obj, BaseException):
        raise ValueError(f"{name!r} is not a class")
    return obj
