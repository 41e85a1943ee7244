"""What every ``clusterspace`` command shares on the terminal and around its run: progress bars, the notice
of a first compile, the signals that end it, where its files go, and the specs of the flags that mirror a
mission field. The commands themselves live in :mod:`clusterspace.cli` and in the ``commands`` modules of
their packages (``ros2``, ``pilot``, ``studies``); all of them use these.

Nothing here imports numba or the mission schema at import time, so that ``clusterspace --help`` stays quick.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clusterspace.errors import Interrupted
from clusterspace.parameters import Spec, field_spec

if TYPE_CHECKING:
    from clusterspace.missions import Mission

__all__ = ["COMPILE_NOTICE", "SIGNALS", "CompileNotice", "Signals", "check_duration", "compiling",
           "controller_kernels", "duration_spec", "handled", "load_mission", "load_plugins", "output_folder",
           "plugin_option", "progress_bar", "seed_spec", "show_progress"]


def progress_bar(enabled: bool, label: str = "simulating") -> Callable[[int, int], None] | None:
    """A one-line progress bar on stderr, named ``label``, called with ``(done, total)`` (None unless
    ``enabled``: see :func:`show_progress`). It shows after a second, so quick runs stay quiet."""
    if not enabled:
        return None
    start = time.perf_counter()
    shown = [-1]

    def update(done: int, total: int) -> None:
        if time.perf_counter() - start < 1.0 and done < total:
            return
        percent = 100 * done // total
        if percent == shown[0]:
            return
        shown[0] = percent
        bar = "#" * (percent // 4)
        sys.stderr.write(f"\r{label} [{bar:<25}] {percent:3d}%")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return update


def show_progress() -> bool:
    """Progress bars on a terminal only, never in CI."""
    return sys.stderr.isatty() and not os.environ.get("CI")


class CompileNotice:
    """The notice on stderr that kernels compile (the first run after installing): otherwise a minute
    without output looks like a hang. A command says it beforehand where it knows (:meth:`expect`), and
    :meth:`watching` says it the moment numba really starts to compile anything it did not announce,
    whatever the state of the cache (another clone's, a touched file, a kernel outside the big entry
    points). Said once per command."""

    def __init__(self) -> None:
        self.said = False

    def say(self, what: str = "kernels") -> None:
        print(f"clusterspace: compiling the {what} for this installation (once; about a minute) ...",
              file=sys.stderr, flush=True)
        self.said = True

    @contextlib.contextmanager
    def watching(self) -> Iterator[None]:
        """Inside the block (a whole command: :func:`clusterspace.cli.main`), the first real compile that
        nothing announced is said, and so is each user cluster's (:func:`clusterspace._jit.announced`:
        seconds, not a minute)."""
        from clusterspace._jit import compiles

        self.said = False

        def first(what: str | None) -> None:
            if what is not None:
                print(f"clusterspace: compiling {what} (once; a few seconds) ...", file=sys.stderr,
                      flush=True)
            elif not self.said:
                self.say()

        try:
            with compiles(first):
                yield
        finally:
            self.said = False

    @contextlib.contextmanager
    def expect(self, name: str) -> Iterator[None]:
        """Say beforehand that the kernels of ``name`` (``simulation`` or ``controller``) will compile in the
        block, when they have not been compiled into this installation's cache yet."""
        from clusterspace._jit import mark_compiled, needs_compile

        if needs_compile(name) and not self.said:
            self.say(f"{name} kernels")
        yield
        mark_compiled(name)


#: The compile notice of the running command.
COMPILE_NOTICE = CompileNotice()


def compiling(name: str = "simulation") -> contextlib.AbstractContextManager[None]:
    """Say so on stderr when the kernels behind a command will compile (:class:`CompileNotice`). ``name``:
    ``simulation`` (the simulation loop: ``run``, ``batch``, the studies, the pilot's simulator) or
    ``controller`` (the live :class:`~clusterspace.control.controller.ClusterController`: ``bridge``,
    ``pilot --bridge``)."""
    return COMPILE_NOTICE.expect(name)


def controller_kernels(mission: Mission) -> None:
    """Load the live controller's kernels for ``mission`` before a live loop starts (``bridge``, ``pilot
    --bridge``), compiling them first if this installation has not, and saying so: the loop's first tick
    then does not wait for them."""
    from clusterspace.control.controller import ClusterController

    with compiling("controller"):
        ClusterController(mission)


@contextlib.contextmanager
def handled(handler: Callable[[int, Any], None]) -> Iterator[None]:
    """``handler`` for SIGINT and SIGTERM inside the block (the previous handlers come back after)."""
    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


class Signals:
    """SIGINT and SIGTERM raise :class:`~clusterspace.errors.Interrupted` while a command runs
    (:meth:`installed`); ``last`` is the number of the last one received."""

    def __init__(self) -> None:
        self.last: int | None = None

    def handle(self, signum: int, frame: object) -> None:
        self.last = signum
        raise Interrupted(signum)

    @contextlib.contextmanager
    def installed(self) -> Iterator[None]:
        import threading

        if threading.current_thread() is not threading.main_thread():
            yield
            return
        self.last = None
        with handled(self.handle):
            yield

    def status(self) -> int:
        """The exit status of a command that the last signal ended: 128 + its number (SIGINT if none)."""
        return 128 + (self.last or signal.SIGINT)


#: The signal handlers of the running command (:func:`clusterspace.cli.main` installs them).
SIGNALS = Signals()


def plugin_option(parser: argparse.ArgumentParser, what: str = "the mission is read") -> None:
    """``--plugin MODULE_OR_FILE`` (repeatable): code that registers user clusters, imported before
    ``what`` (:mod:`clusterspace.clusters.plugins`)."""
    parser.add_argument("--plugin", action="append", default=[], metavar="MODULE_OR_FILE",
                        help="a Python file (*.py, relative to the current folder) or an importable module "
                             "that registers user clusters (clusterspace.clusters.user.register_cluster), "
                             f"imported before {what}; repeatable. See docs/clusters.md")


def load_plugins(args: argparse.Namespace) -> tuple[str, ...]:
    """Import the command's ``--plugin`` modules and files, in order, and return them resolved (files as
    absolute paths). A plugin that is not found or fails is a one-line error naming ``--plugin``."""
    from clusterspace.clusters.plugins import load
    from clusterspace.errors import PluginError

    resolved = []
    for plugin in args.plugin:
        try:
            resolved.append(load(plugin))
        except PluginError as exc:
            raise PluginError(f"--plugin: {exc}") from None
    return tuple(resolved)


def load_mission(args: argparse.Namespace, name: str) -> Mission:
    """The mission ``name`` (a file or a built-in) of a command, with its ``--plugin`` modules and files:
    imported before the file is read, and carried by the mission (a batch's workers load them too)."""
    from clusterspace.io.missions import load_mission as read

    return read(name, plugins=load_plugins(args))


def output_folder(args: argparse.Namespace, parent: Path, label: str) -> Path:
    """``--out`` (claimed when written), or a new folder ``parent/<time>-<label>`` with ``parent/latest``."""
    from clusterspace.io.runs import LATEST, new_run_folder

    if args.out:
        return Path(args.out)
    latest = parent / LATEST
    if latest.exists() and not latest.is_symlink():
        print(f"clusterspace: warning: {latest} is not a link (a folder or file of yours?): it is left as "
              "it is and does not point at this run", file=sys.stderr)
    return new_run_folder(parent, label)


def check_duration(mission: Mission, duration: float | None) -> None:
    """``--duration`` against the mission's rule on the number of control ticks (its own range is checked
    by :func:`duration_spec` when it is parsed)."""
    expected = None if duration is None else mission.tick_limit(duration)
    if expected is not None:
        raise ValueError(f"--duration: expected {expected}, got {duration:g} s")


# The flags that mirror a mission field take its spec (clusterspace.errors.flag_type calls these when the
# flag is given: the schema imports numba).
def seed_spec() -> Spec:
    """The spec of ``seed`` (``--seed``, ``--first-seed``)."""
    from clusterspace.missions import Mission

    return field_spec(Mission, "seed")


def duration_spec() -> Spec:
    """The spec of ``duration`` (``--duration``)."""
    from clusterspace.missions import Mission

    return field_spec(Mission, "duration")
