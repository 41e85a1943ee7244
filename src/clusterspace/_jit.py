"""Kernels: how every compiled function of clusterspace is made, and the switch that runs them as Python.

clusterspace has one implementation of each behaviour, written as plain Python functions over scalars
and preallocated arrays ("kernels"). This module compiles them with numba:

- :func:`kernel` — ``numba.njit`` with ``cache=True`` (compiled once per installation and source
  version, then loaded from disk), numpy's floating-point semantics (``x/0`` is inf or NaN, never an
  exception) and without numba's runtime (``_nrt=False``): a kernel never allocates, every array comes
  from the caller, and no reference counts are kept — with them, every call that passes the named
  parameter and state tuples (dozens of arrays) counted each array atomically, which cost more than
  the arithmetic. Stages that take those tuples are inlined (``inline=True``).
- :func:`kinematic` — a cluster's kinematics (forward, inverse, Jacobian products, singularity tests)
  compiled as a C-callable function with a fixed signature (:mod:`clusterspace.clusters.abi`). The
  simulation kernels call them through their address (:func:`function_at`), so one compiled loop
  serves every cluster — built-in, ``polygon(n)`` and user-defined — and compiling a new cluster costs
  only its own small functions.
- :func:`elementwise` — a scalar kernel as a numpy ufunc (broadcasting over any batch shape), callable
  from other kernels too.

Nothing compiles at import: kernels compile (or load from the cache) on their first call.

``CLUSTERSPACE_JIT=0`` (or numba's own ``NUMBA_DISABLE_JIT=1``) turns all of it off: the decorators
return the Python functions unchanged, so the same source runs interpreted — for a debugger, for
coverage, and for the tests that compare a compiled run with an interpreted one.

The compiled code is cached under :func:`cache_dir`, in a folder named by a hash of the source of every
module that holds kernels and of what they import (:func:`kernel_files`), of where the package is and of
the files' times: numba checks only the file of each function, so a change to a kernel that another one
calls would otherwise leave a stale cache behind, and a second copy of the package (another clone sharing
the cache) needs kernels of its own. :func:`needs_compile` says beforehand whether a command will
compile; :func:`compiles` tells when numba really does, whatever the cache.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import itertools
import os
import re
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, TypeVar, cast

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["JIT", "KERNEL_MODULES", "address", "announced", "cache_dir", "compiles", "elementwise",
           "function_at", "kernel", "kernel_files", "kinematic", "mark_compiled", "needs_compile",
           "specialised", "split", "threads"]

_F = TypeVar("_F", bound=Callable[..., Any])

#: Whether kernels are compiled (``CLUSTERSPACE_JIT=0`` or ``NUMBA_DISABLE_JIT=1``: run as Python).
JIT: bool = (os.environ.get("CLUSTERSPACE_JIT", "1").strip().lower() not in {"0", "false", "no", "off"}
             and not numba.config.DISABLE_JIT)

_PACKAGE = Path(__file__).resolve().parent

#: A kernel's decorator, and a module-level import of the package's modules (``from clusterspace.x import
#: a, b`` or ``import clusterspace.x``; imports inside functions and ``TYPE_CHECKING`` blocks are indented,
#: and what they load is not compiled into a kernel).
_DECORATOR = re.compile(r"^\s*@(?:kernel|kinematic|elementwise)\(", re.M)
_IMPORT = re.compile(r"^(?:from[ \t]+clusterspace((?:\.\w+)*)[ \t]+import[ \t]+(?:\(([^)]*)\)|([\w \t,]+))|"
                     r"import[ \t]+clusterspace((?:\.\w+)+))", re.M)


def kernel_files(package: Path = _PACKAGE) -> tuple[Path, ...]:
    """The source files that compiled kernels depend on, sorted: every module of ``package`` that holds a
    kernel (:func:`kernel`, :func:`kinematic`, :func:`elementwise`), and every module those import at
    module level, and so on (their constants and functions are compiled into the kernels). Found from
    the source, so that a new kernel module is never left out of :func:`_source_hash`; numba itself
    checks only the file of each kernel."""
    texts = {path: path.read_text(encoding="utf-8") for path in package.rglob("*.py")}

    def modules(dotted: str) -> list[Path]:   # ".x.y" -> x/y.py or x/y/__init__.py (when they exist)
        base = package.joinpath(*dotted.strip(".").split(".")) if dotted else package
        return [path for path in (base.with_suffix(".py"), base / "__init__.py") if path in texts]

    todo = [path for path, text in texts.items() if _DECORATOR.search(text)] + modules("._jit")
    found: set[Path] = set()
    while todo:
        path = todo.pop()
        if path in found:
            continue
        found.add(path)
        for origin, listed, names, plain in _IMPORT.findall(texts[path]):
            todo += modules(plain or origin)
            for name in (listed or names).replace(",", " ").split():   # "from clusterspace.x import y": y
                todo += modules(f"{origin}.{name}")                    # may be a module

    return tuple(sorted(found))


#: The files (relative to the package) whose source the compiled cache depends on (:func:`kernel_files`).
KERNEL_MODULES = tuple(path.relative_to(_PACKAGE).as_posix() for path in kernel_files())


def _source_hash(package: Path = _PACKAGE) -> str:
    """A short hash of what numba's cache of the kernels of ``package`` is valid for: numba's version,
    where the package is (numba keys its cache files by each source file's path), and the source of its
    :func:`kernel_files` with each file's modification time and size (numba's cache of a file is stale
    once they change, even with the same bytes)."""
    digest = hashlib.sha256(numba.__version__.encode())
    digest.update(os.fsencode(package))
    for file in kernel_files(package):
        stat = file.stat()
        digest.update(file.relative_to(package).as_posix().encode())
        digest.update(f"{stat.st_mtime_ns} {stat.st_size}".encode())
        digest.update(file.read_bytes())
    return digest.hexdigest()[:16]


def _cache_root() -> Path:
    """``$CLUSTERSPACE_CACHE_DIR``, else ``$XDG_CACHE_HOME/clusterspace``, else ``~/.cache/clusterspace``."""
    explicit = os.environ.get("CLUSTERSPACE_CACHE_DIR")
    if explicit:
        return Path(explicit).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "clusterspace"


#: Kernel folders of other source versions unused for this long are removed (s).
STALE_CACHE_AGE = 30 * 86400.0


def _prepare_cache() -> Path:
    """Create this source version's kernel folder and point numba's cache at it; fall back to a
    temporary folder when the home directory is not writable. Folders of other versions are kept (two
    checkouts may share the cache) until unused for :data:`STALE_CACHE_AGE`."""
    version = f"kernels-{_source_hash()}"
    for root in (_cache_root(), Path(tempfile.gettempdir()) / f"clusterspace-{os.getuid()}"):
        folder = root / version
        try:
            folder.mkdir(parents=True, exist_ok=True)
            os.utime(folder)
        except OSError:
            continue
        now = time.time()
        for old in root.glob("kernels-*"):
            try:
                stale = old != folder and now - old.stat().st_mtime > STALE_CACHE_AGE
            except OSError:
                continue
            if stale:
                shutil.rmtree(old, ignore_errors=True)
        return folder
    raise OSError(f"clusterspace: no writable folder for compiled kernels under {_cache_root()}")


_CACHE = _prepare_cache()  # also without JIT: generated user clusters live there
if JIT:
    numba.config.CACHE_DIR = str(_CACHE)


def cache_dir() -> Path:
    """The folder of the compiled kernels of this source version (and of generated user clusters)."""
    return _CACHE


def needs_compile(name: str) -> bool:
    """Whether the kernels of the entry point ``name`` (e.g. ``"simulation"``) have not been compiled into
    this source version's cache yet (by :func:`mark_compiled`), so a first call will compile them — what
    a command says before it starts."""
    return JIT and not (_CACHE / f"{name}.compiled").exists()


def mark_compiled(name: str) -> None:
    """Record that the kernels of ``name`` are in the cache (see :func:`needs_compile`)."""
    if JIT:
        (_CACHE / f"{name}.compiled").touch()


#: The kind of numba event (:mod:`numba.core.event`) that :func:`announced` sends: a compile that numba
#: does not announce itself (it compiles C callbacks without its ``numba:compile`` event).
COMPILE_EVENT = "clusterspace:compile"


@contextlib.contextmanager
def compiles(callback: Callable[[str | None], None]) -> Iterator[None]:
    """Inside the block, call ``callback(None)`` once, when numba starts to compile a kernel (a cache miss;
    loading from the cache is not compiling), and ``callback(what)`` whenever :func:`announced` says that
    ``what`` compiles: what makes the compile notice true whatever the cache's state. Uses numba's event
    API (``numba:compile`` and :data:`COMPILE_EVENT`)."""
    if not JIT:
        yield
        return
    from numba.core import event

    class First(event.Listener):   # type: ignore[misc]
        called = False

        def on_start(self, ev: event.Event) -> None:
            if not self.called:
                self.called = True
                callback(None)

        def on_end(self, ev: event.Event) -> None:
            pass

    class Announced(event.Listener):   # type: ignore[misc]
        def on_start(self, ev: event.Event) -> None:
            callback(str(ev.data))

        def on_end(self, ev: event.Event) -> None:
            pass

    with event.install_listener("numba:compile", First()), event.install_listener(COMPILE_EVENT, Announced()):
        yield


@contextlib.contextmanager
def announced(name: str, what: str) -> Iterator[None]:
    """Around code that compiles the C callbacks ``name`` (:func:`kinematic`: numba compiles them without
    its compile event), e.g. ``"user_clusters/<module>"``: when :func:`needs_compile` says they are not in
    the cache yet, tell the :func:`compiles` blocks that ``what`` compiles; once the block succeeds, mark
    them compiled."""
    if needs_compile(name):
        from numba.core import event

        with event.trigger_event(COMPILE_EVENT, data=what):
            yield
    else:
        yield
    mark_compiled(name)


def kernel(*, inline: bool = False) -> Callable[[_F], _F]:
    """Compile a kernel (see the module docstring); ``inline`` inlines it into its callers at numba's
    level (see :func:`_inline_here`). Kernels release the GIL, so Python threads run them in parallel
    (:func:`split`)."""
    if not JIT:
        return lambda function: function
    options: dict[str, Any] = {"cache": True, "error_model": "numpy", "_nrt": False, "nogil": True}
    if not inline:
        return lambda function: _typed_plainly(numba.njit(**options)(function))

    def inlined(function: _F) -> _F:
        _INLINED.add(function)
        return cast(_F, numba.njit(inline=_inline_here, **options)(function))

    return inlined


def _typed_plainly(dispatcher: Any) -> Any:
    """``dispatcher`` compiled for plain types when a kernel calls it with constants: an ``int`` argument,
    not the literal ``0`` (numba's default specialises a kernel for every constant it is passed, and,
    while it infers a caller's types, for the first value of a variable that changes later, such as a
    counter that starts at 0: the safety solver's kernels compiled four and five times each). The hook is
    numba's ``Dispatcher.get_call_template``, which typing a call from a kernel goes through, overridden on
    this one dispatcher; a call from Python is typed from its values, never as literals."""
    resolve = dispatcher.get_call_template

    def get_call_template(args: Any, kws: Any) -> Any:
        plain = {key: types.unliteral(value) for key, value in kws.items()}
        return resolve(tuple(types.unliteral(a) for a in args), plain)

    dispatcher.get_call_template = get_call_template
    return dispatcher


#: The Python functions of the kernels compiled with ``inline=True``.
_INLINED: set[Any] = set()


def _inline_here(call: Any, caller: Any, callee: Any) -> bool:
    """numba's inlining decision for a call to an ``inline=True`` kernel: inline it unless the caller is an
    inlined kernel itself, being prepared for its own inlining — the call is then inlined a moment later,
    into the kernel being compiled, once the caller's body is there.

    Every kernel ends up with the same code as with numba's ``inline="always"``, which inlines the nested
    calls first: but numba copies an inlined body block by block, each block with every variable of the
    body, so a nested stage (the controller's :func:`~clusterspace.control.step.step`, its stages inlined)
    cost the simulation loop's cold start about 6 s of copying."""
    return caller.func_id.func not in _INLINED


def threads() -> int:
    """How many threads :func:`split` uses: numba's thread count (``NUMBA_NUM_THREADS``, by default the
    number of CPUs)."""
    return max(1, int(numba.config.NUMBA_NUM_THREADS))


#: Worker threads, made on first use in a process (a forked child has none of its parent's threads),
#: keyed by process id and thread count.
_pools: dict[tuple[int, int], ThreadPoolExecutor] = {}


def split(function: Callable[..., Any], count: int, *args: Any, minimum: int = 2,
          slots: int | None = None) -> None:
    """Run ``function(slot, start, stop, *args)`` over ``range(count)`` cut into at most :func:`threads`
    (and ``slots``) slices, each on its own thread (a kernel releases the GIL; numpy releases it while it
    fills an array), and wait for all. ``slot`` numbers the slices from 0: the scratch a slice may use while
    the others run (a caller with scratch for ``slots`` slices passes it). Fewer than ``minimum`` items per
    thread, or without JIT: on the calling thread, slot 0."""
    workers = min(threads(), count // max(minimum, 1), count if slots is None else slots)
    if workers <= 1 or not JIT:
        function(0, 0, count, *args)
        return
    key = (os.getpid(), workers)
    if key not in _pools:
        _pools[key] = ThreadPoolExecutor(workers, thread_name_prefix="clusterspace")
    edges = [round(i * count / workers) for i in range(workers + 1)]
    jobs = [_pools[key].submit(function, slot, a, b, *args)
            for slot, (a, b) in enumerate(itertools.pairwise(edges))]
    for job in jobs:
        job.result()


def specialised(function: Any, *args: Any) -> Callable[..., Any]:
    """``function`` (a :func:`kernel`) compiled for the types of ``args`` and callable without numba's
    dispatch: a live loop that calls a kernel thousands of times with arguments of the same types saves
    the 10-20 µs that typing the dozens of arrays of its parameter tuples costs on every call. The
    arguments of every call must have exactly those types (the caller builds them). Without JIT: the
    function itself."""
    if not JIT:
        return cast(Callable[..., Any], function)
    key = (function, _type_key(args))
    if key not in _entry_points:  # numba's typeof of the loop's hundreds of arrays takes milliseconds
        signature = tuple(numba.typeof(a) for a in args)
        function.compile(signature)
        _entry_points[key] = function.overloads[signature].entry_point
    return _entry_points[key]


#: The entry points :func:`specialised` has made, by kernel and :func:`_type_key` of the arguments.
_entry_points: dict[tuple[Any, Any], Callable[..., Any]] = {}


def _type_key(value: Any) -> Any:
    """What numba's type of ``value`` depends on, found fast: an array's dtype, dimensions, layout and
    writability; a tuple's class (a named tuple's too) and items; a Python number's class (and whether an
    int needs 64 bits); anything else is typed by numba itself."""
    kind = type(value)
    if kind is np.ndarray:
        flags = value.flags
        return value.dtype, value.ndim, flags.c_contiguous, flags.f_contiguous, flags.writeable
    if isinstance(value, tuple):
        return kind, *(_type_key(item) for item in value)
    if kind is int:
        return kind, value.bit_length() < 64
    if kind is bool or kind is float:
        return kind
    return numba.typeof(value)


def kinematic(signature: Any) -> Callable[[_F], Any]:
    """Compile a cluster kinematics function as a C-callable of ``signature`` (cached); call it from
    kernels through :func:`address` and :func:`function_at`."""
    if not JIT:
        return lambda function: function
    return cast(Callable[[_F], Any], numba.cfunc(signature, cache=True, error_model="numpy"))


def address(function: Any) -> Any:
    """What a kernel needs to call a :func:`kinematic` function: its address (an ``int``), or the Python
    function itself when kernels run as Python."""
    return int(function.address) if JIT else function


def function_at(signature: Any) -> Callable[[Any], Any]:
    """A kernel-callable ``f(address)`` that returns the :func:`kinematic` function at ``address`` as a
    first-class function of ``signature``, to be called like the function itself.

    An address (an ``int``) crosses from Python to a kernel for free; a compiled function object passed
    as an argument costs tens of microseconds per call to type and unbox. Without JIT, the "address" is
    the function and this returns it."""
    if not JIT:
        return lambda function: function
    function_type = types.FunctionType(signature)

    @intrinsic  # type: ignore[untyped-decorator]
    def at(typingctx: Any, value: Any) -> Any:
        if not isinstance(value, types.Integer):
            return None

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            # numba's first-class function value: the C address, no Python object, no JIT address
            # (a null jit_addr makes the call go through the C address).
            pointer = context.get_value_type(types.voidptr)
            value = cgutils.create_struct_proxy(function_type)(context, builder)
            value.c_addr = builder.inttoptr(args[0], pointer)
            value.py_addr = pointer(None)
            value.jit_addr = pointer(None)
            return value._getvalue()

        return function_type(value), codegen

    return cast(Callable[[Any], Any], at)


def elementwise() -> Callable[[_F], _F]:
    """Compile a scalar kernel as a numpy ufunc: it broadcasts over arrays of any shape in Python, and
    other kernels call it on scalars. Its loops are compiled (or loaded from the cache) on first use, for
    the types of that use, so importing it costs nothing."""
    if JIT:
        return cast(Callable[[_F], _F], numba.vectorize(cache=True))

    def python(function: _F) -> _F:
        vectorised = np.vectorize(function, otypes=[np.float64])

        def call(*args: Any) -> Any:
            if all(np.ndim(a) == 0 for a in args):
                return function(*args)
            return vectorised(*args)

        functools.update_wrapper(call, function)   # its name, docstring and signature
        return cast(_F, call)

    return python
