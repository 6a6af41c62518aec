"""The per-law kernel, compiled once per code version and kept on disk.

:func:`make_advance` returns the kernel of :mod:`.kernel` for one controller law, with the call signature
of :func:`.kernel._build_advance`'s ``advance``.

- **The registry's laws** share one compiled kernel that takes the law as an integer (a switch over the
  laws: the same machine code for each law as its own kernel, one extra compare per control period). Its
  module is *generated* into numba's cache directory (``lateral_cache.numba_cache_dir()/kernels/``) from
  the source of ``_build_advance``'s kernel, so numba's file cache applies to it: the first process of a
  code version compiles it (``lateral-study warmup`` does it ahead; 15-25 s on the project's machine, the
  laws inlined, with a progress line on stderr), every later one loads it (about 20 ms). The directory is
  keyed on the sources, so a stale kernel is never loaded; the generated file names each law's module and
  the hash of its source file, so numba also sees a change of the law table.
- **Any other law** (a test's probe, a script's own :class:`~controllers.base.ControllerSpec`) gets the
  closure kernel of ``_build_advance``, compiled in every process (about 1 s).
- Beside each kernel, the offline loop over SUMO steps (:mod:`.episode`) bound to the same law
  (``make_advance(step).episode``), generated into the same module from ``_build_episode``'s source.

Measured on the project's 2-vCPU machine (2026-12-15): a generated module per law gives the same run
time, but costs 1.0-1.6 s per law cold (9.5 s for all eight, against 2.2 s for the one switch kernel
with calls) and the same ~20 ms warm; so the switch kernel is kept. The laws, the RK4 step and the
observation are inlined into it at numba's level (3 % less time per control period in the realistic
configuration, 14 % in the paper's, measured; at the price of a longer first compile). Without a
writable cache directory the switch kernel is compiled in memory (once per process for all laws).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import inspect
import sys
import textwrap
import time
from pathlib import Path

from vehiclemodel import jitcache as lateral_cache

from . import episode as _episode
from . import kernel as _kernel
from .results import atomic_write_text

_CALL = "cmd = ctrl_step(seen, nom, gains, mem, diag)"
_DEF = "def advance(x, t0,"
_EPISODE_CALL = "advance_fn(x, t0,"
_EPISODE_DEF = "def episode(i0,"
_NOTICE_FILE_SUFFIX = ".compiled"


def notice(msg: str) -> None:
    """Progress lines of a kernel compile (stderr; tests and the warm-up may replace it)."""
    print(msg, file=sys.stderr, flush=True)


def _law_source_hash(step) -> str:
    try:
        f = inspect.getsourcefile(step.py_func)
        return hashlib.sha256(Path(f).read_bytes()).hexdigest()[:16] if f else "?"
    except (OSError, TypeError):
        return "?"


@functools.cache
def law_table() -> tuple[tuple[str, object], ...]:
    """(name, step) of the registry's laws that can be imported by module and name (all of them), and the
    step API's law (``controllers.external``: its command comes from Python)."""
    from controllers import external
    from controllers.registry import CONTROLLERS

    out = []
    for name, spec in {**CONTROLLERS, external.SPEC.name: external.SPEC}.items():
        fn = getattr(spec.step, "py_func", None)
        if fn is None:
            continue
        try:
            mod = importlib.import_module(fn.__module__)
        except ImportError:
            continue
        if getattr(mod, fn.__qualname__, None) is spec.step:
            out.append((name, spec.step))
    return tuple(out)


def _kernel_body() -> str:
    """The source of ``_build_advance``'s kernel, at module level, with the law as the first argument."""
    src = inspect.getsource(_kernel._build_advance)
    lines = src.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.strip().startswith("def advance("))
    end = next(i for i, ln in enumerate(lines) if ln.strip() == "return advance")
    body = textwrap.dedent("\n".join(lines[start:end])) + "\n"
    for old in (_CALL, _DEF):
        if body.count(old) != 1:
            raise RuntimeError(f"kernel_cache: expected one {old!r} in kernel._build_advance")
    return body.replace(_DEF, "def advance(law, x, t0,").replace(_CALL, "cmd = _law(law, seen, nom, gains, mem, diag)")


def _episode_body() -> str:
    """The source of :func:`.episode._build_episode`'s loop, at module level, calling this module's switch
    kernel with the law as the first argument."""
    src = inspect.getsource(_episode._build_episode)
    lines = src.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.strip().startswith("def episode("))
    end = next(i for i, ln in enumerate(lines) if ln.strip() == "return episode")
    body = textwrap.dedent("\n".join(lines[start:end])) + "\n"
    for old in (_EPISODE_CALL, _EPISODE_DEF):
        if body.count(old) != 1:
            raise RuntimeError(f"kernel_cache: expected one {old!r} in episode._build_episode")
    return body.replace(_EPISODE_DEF, "def episode(law, i0,").replace(_EPISODE_CALL, "advance(law, x, t0,")


def kernel_source(table=None, cache: bool = True) -> str:
    """The generated module: imports, the law switch ``_law``, the kernel ``advance`` and the offline loop
    over SUMO steps ``episode`` (:mod:`.episode`)."""
    table = law_table() if table is None else table
    head = [
        '"""Generated by sumo_bridge.sim.kernel_cache from sumo_bridge.sim.kernel: do not edit."""',
        "",
        "from numba import njit",
        "",
        "import sumo_bridge.sim.kernel as _kernel_module",
        "",
        "# the kernel's source below sees the names it sees in kernel.py",
        'globals().update({k: v for k, v in vars(_kernel_module).items() if not k.startswith("__")})',
        "",
    ]
    for i, (name, step) in enumerate(table):
        fn = step.py_func
        head.append(f"from {fn.__module__} import {fn.__qualname__} as _law_{i}  # {name}; source "
                    f"{_law_source_hash(step)}")
    head += ["", "# inlined into the kernel at numba's level (the same arithmetic, so the same rows to the bit): 3-14 %",
             "# less time per control period than calls (measured 2026-12-15), several s more to compile, once",
             'rk4_step = njit(inline="always", error_model="numpy")(rk4_step.py_func)',
             'rk4_step_exact_actuator = njit(inline="always", error_model="numpy")(rk4_step_exact_actuator.py_func)',
             'fill_obs = njit(inline="always", error_model="numpy")(fill_obs.py_func)']
    head += [f'_law_{i} = njit(inline="always", error_model="numpy")(_law_{i}.py_func)' for i in range(len(table))]
    head += ["", "", f'@njit(cache={cache}, inline="always", error_model="numpy")',
             "def _law(law, obs, nom, gains, mem, diag):",
             '    """The law with index ``law`` of the table above (NaN for an unknown index)."""']
    for i in range(len(table)):
        head += [f"    if law == {i}:", f"        return _law_{i}(obs, nom, gains, mem, diag)"]
    head += ["    return np.nan", "", ""]
    deco = f'@njit(cache={cache}, error_model="numpy")\n'
    return "\n".join(head) + deco + _kernel_body() + "\n\n" + deco + _episode_body()


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text)  # a concurrent reader sees the old module or the new one, never half


def _import_file(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # numba's cache finds the module by name when it loads the kernel
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return mod


class RegistryKernel:
    """The generated switch kernel: ``dispatcher`` (numba), ``index`` {step: law number}, ``path`` of the
    generated module (None if compiled in memory)."""

    def __init__(self):
        table = law_table()
        self.index = {step: i for i, (_n, step) in enumerate(table)}
        self.names = tuple(n for n, _s in table)
        cache_dir = lateral_cache.configure_numba()
        text = kernel_source(table, cache=cache_dir is not None)
        digest = hashlib.sha256(text.encode()).hexdigest()[:12]
        modname = f"_lateral_study_kernel_{digest}"
        self.path = None
        if cache_dir is not None:
            path = cache_dir / "kernels" / f"{modname}.py"
            try:
                if not path.is_file() or path.read_text() != text:
                    _write_atomic(path, text)
                self.path = path
            except OSError:
                self.path = None
        if self.path is not None:
            mod = _import_file(modname, self.path)
        else:  # no disk cache: compile in memory, once per process for all laws
            mod = type(sys)(modname)
            sys.modules[modname] = mod
            exec(compile(text, f"<{modname}>", "exec"), mod.__dict__)
        self.dispatcher = mod.advance
        self.episode = mod.episode
        self._primed = False

    @property
    def marker(self) -> Path | None:
        """A file written after the first successful compile of this kernel (no marker: the first call
        compiles, and says so)."""
        return None if self.path is None else self.path.with_suffix(_NOTICE_FILE_SUFFIX)

    def first_call(self, args, episode_args=None) -> None:
        """Call the kernel once with ``args`` (a run's real argument types, ``n_ctrl`` = 0), and the offline
        loop with ``episode_args`` (no steps) if given, so both are compiled or loaded before the run's
        clock starts; says so on stderr when it compiles."""
        if self._primed and (episode_args is None or self._episode_primed):
            return
        cold = self.marker is None or not self.marker.exists()
        t0 = time.perf_counter()
        if cold:
            notice(f"compiling the simulation kernel for {len(self.names)} controller laws (once per code "
                   "version; `lateral-study warmup` does it ahead) ...")
        self.dispatcher(*args)
        if episode_args is not None:
            self.episode(*episode_args)
            self._episode_primed = True
        if cold:
            notice(f"compiled the simulation kernel in {time.perf_counter() - t0:.1f} s")
            if self.marker is not None:
                try:
                    self.marker.write_text(f"{time.perf_counter() - t0:.3f}\n")
                except OSError:
                    pass
        self._primed = True

    _episode_primed = False


@functools.cache
def registry_kernel() -> RegistryKernel:
    return RegistryKernel()


class LawKernel(functools.partial):
    """A kernel bound to one law (``functools.partial`` of the dispatcher: no Python frame per call); call it
    like ``_build_advance``'s ``advance``. ``owner``: the RegistryKernel, or None for a closure kernel;
    ``episode``: the offline loop over SUMO steps bound to the same law (:mod:`.episode`), called like
    ``_build_episode``'s ``episode``."""

    owner = None
    episode = None

    def first_call(self, args, episode_args=None) -> None:
        """Compile or load before the run's clock starts (``args`` with ``n_ctrl`` = 0; ``episode_args``
        with no steps, to prime the offline loop too)."""
        if self.owner is not None:
            self.owner.first_call((*self.args, *args),
                                  None if episode_args is None else (*self.args, *episode_args))
        else:
            self(*args)
            if episode_args is not None:
                self.episode(*episode_args)


@functools.cache
def make_advance(ctrl_step):
    """The kernel for one controller law (memoised per law): the registry's switch kernel bound to the
    law's number, or the per-process closure kernel for a law outside the registry."""
    if ctrl_step in {s for _n, s in law_table()}:
        rk = registry_kernel()
        k = LawKernel(rk.dispatcher, rk.index[ctrl_step])
        k.owner = rk
        k.episode = functools.partial(rk.episode, rk.index[ctrl_step])
        return k
    adv = _kernel._build_advance(ctrl_step)
    k = LawKernel(adv)
    k.episode = _episode._build_episode(adv)
    return k


__all__ = ["make_advance", "registry_kernel", "law_table", "kernel_source", "notice"]
