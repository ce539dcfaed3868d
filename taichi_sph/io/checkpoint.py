"""The full state of a running solver, for restart: gathered from its parts, kept in the run's
HDF5 file (group ``/checkpoint``, replaced at each checkpoint) and put back into a freshly built
solver of the same configuration, so that the resumed run continues bitwise.

What is gathered from each object (one level deep, by attribute name): every Taichi field
(particles, stresses, history variables, neighbour grid and Verlet lists, probe records), every
NumPy array and every int/float/bool attribute (time, step counters, binning counters, the
particle order after a sort). Fields in dicts (``ParticleState.extra``) are included. Nothing
random is drawn in the solvers, so there is no random state to keep.
"""
from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from ..errors import TaichiSPHError

GROUP = "checkpoint"


def _field_type():
    from taichi.lang.field import Field
    return Field


def gather(objs: dict) -> tuple[dict, dict]:
    """``objs``: name -> object. Returns (arrays, scalars): ``"name.attr"`` -> ndarray of every
    Taichi field and NumPy array, and -> value of every int/float/bool attribute."""
    Field = _field_type()
    arrays, scalars = {}, {}
    for oname, obj in objs.items():
        if obj is None:
            continue
        for attr, v in vars(obj).items():
            key = f"{oname}.{attr}"
            if isinstance(v, Field):
                arrays[key] = v.to_numpy()
            elif isinstance(v, np.ndarray):
                arrays[key] = v
            elif isinstance(v, (bool, int, float, np.integer, np.floating)):
                scalars[key] = v.item() if isinstance(v, np.generic) else v
            elif isinstance(v, dict) and v and all(isinstance(f, Field) for f in v.values()):
                for k, f in v.items():
                    arrays[f"{key}[{k}]"] = f.to_numpy()
    return arrays, scalars


def scatter(objs: dict, arrays: dict, scalars: dict):
    """Put gathered state back (the objects must be built with the same configuration)."""
    Field = _field_type()
    for key, a in arrays.items():
        oname, attr = key.split(".", 1)
        obj = objs.get(oname)
        if obj is None:
            raise TaichiSPHError(f"checkpoint: no object {oname!r} to restore {key!r} into")
        sub = None
        if attr.endswith("]") and "[" in attr:
            attr, sub = attr[:-1].split("[", 1)
        _known(obj, attr, key)
        target = getattr(obj, attr)
        if sub is not None:
            target = target[sub]
        if isinstance(target, Field):
            if tuple(target.shape) != tuple(a.shape[:len(target.shape)]):
                raise TaichiSPHError(f"checkpoint: {key} has shape {a.shape}, the solver's "
                                     f"{target.shape}: not the same configuration")
            target.from_numpy(a)
        else:
            setattr(obj, attr, a if a.ndim else a[()])
    for key, v in scalars.items():
        oname, attr = key.split(".", 1)
        if objs.get(oname) is None:
            raise TaichiSPHError(f"checkpoint: no object {oname!r} to restore {key!r} into")
        _known(objs[oname], attr, key)
        setattr(objs[oname], attr, v)


def _known(obj, attr, key):
    """A checkpoint's entry must name state the object has: one it lacks (a checkpoint of code
    whose parts held their state elsewhere) would be set beside the state it was meant for,
    and the run would go on from a half-restored state."""
    if not hasattr(obj, attr):
        raise TaichiSPHError(f"checkpoint: {key!r} is no part of this solver's state (a "
                             f"checkpoint written by another version of the code?)")


def write(f: h5py.File, arrays: dict, scalars: dict, meta: dict):
    """Replace the file's checkpoint by this one (written to a new group, then swapped in, so a
    kill while writing leaves the previous checkpoint whole)."""
    tmp = GROUP + "_new"
    if tmp in f:
        del f[tmp]
    g = f.create_group(tmp)
    for k, a in arrays.items():
        g.create_dataset(k.replace("/", "|"), data=np.asarray(a))
    g.attrs["scalars"] = json.dumps(scalars)
    g.attrs["meta"] = json.dumps(meta)
    f.flush()
    if GROUP in f:
        del f[GROUP]
    f.move(tmp, GROUP)
    f.flush()


def read(path) -> tuple[dict, dict, dict]:
    """(arrays, scalars, meta) of the run file's checkpoint; TaichiSPHError if it has none."""
    try:
        with h5py.File(path, "r") as f:
            if GROUP not in f:
                raise TaichiSPHError(f"{path}: no checkpoint in this run file (it was written "
                                     f"without --checkpoint-every and not stopped by a signal)")
            g = f[GROUP]
            arrays = {k.replace("|", "/"): np.asarray(g[k][()]) for k in g}
            return arrays, json.loads(g.attrs["scalars"]), json.loads(g.attrs["meta"])
    except OSError as e:
        raise TaichiSPHError(f"{path}: cannot read the run file: {e}") from None


def restore(objs: dict, state: tuple, n_particles: int, dt: float) -> tuple[dict, dict]:
    """Put a checkpoint ``state`` = (arrays, scalars, meta) back into a freshly built run's
    ``objs`` after checking it is of this configuration (its particle count and time step);
    the scene's own loop arrays (keys ``loop.*``) are left out of the objects. Returns
    (arrays, meta) for the scene's loop state."""
    from ..errors import ConfigError
    arrays, scalars, meta = state
    if meta.get("n_particles") != n_particles or meta.get("dt") != dt:
        raise ConfigError("the checkpoint is not of this configuration (particles "
                          f"{meta.get('n_particles')} vs {n_particles}, dt {meta.get('dt')} vs {dt})")
    scatter(objs, {k: v for k, v in arrays.items() if not k.startswith("loop.")}, scalars)
    return arrays, meta


def keep(writer, objs: dict, n_particles: int, dt: float, loop: dict, arrays: dict | None = None,
         **meta):
    """Write the full state of ``objs`` into ``writer``'s run file as its checkpoint, with the
    scene's ``loop`` state (step, frames written, ...) and loop ``arrays`` (histories, kept
    under ``loop.<name>``); :func:`restore` checks ``n_particles`` and ``dt`` against them."""
    state, scalars = gather(objs)
    for k, v in (arrays or {}).items():
        state[f"loop.{k}"] = v
    writer.write_checkpoint(state, scalars, dict(loop=loop, n_particles=n_particles, dt=dt, **meta))


class Resumed:
    """The run file a resumed run continues (``resume``) and the one it writes (``h5``): its
    checkpoint ``state`` and its frames up to the checkpoint (``old``) are read first; where
    both are the same file the old one is kept as NAME.h5.interrupted until the resumed run
    ends (:meth:`done`). :meth:`carry` writes the old frames into the new file."""

    def __init__(self, resume, h5):
        from .hdf5 import read_run
        self.state = read(resume)
        self.old = read_run(resume, frames=slice(0, self.state[2]["loop"]["n_frames"]))
        h5 = Path(h5)
        self.interrupted = h5.with_name(h5.name + ".interrupted")
        if Path(resume).resolve() == h5.resolve():
            Path(resume).replace(self.interrupted)

    def carry(self, writer, fields):
        """The frames before the checkpoint, fields ``x``, ``v`` and ``fields``."""
        for k in range(self.old.n_frames):
            writer.write_frame(self.old.frames["t"][k],
                               **{f: self.old.frames[f][k] for f in ["x", "v", *fields]})

    def done(self, stopped):
        """The resumed run has ended (not ``stopped`` by a signal): drop the interrupted file."""
        if stopped is None and self.interrupted.exists():
            self.interrupted.unlink()
