"""User clusters in every command (clusterspace.clusters.plugins): a plugin file or module named by a
mission's ``plugins:`` or by ``--plugin``, an installed package's entry point; in process through
``clusterspace.cli.main``, and in subprocesses that register the cluster and reuse its compiled kernels;
plugins that are not found or fail are one line and exit status 2."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import uuid
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import clusterspace as cs
from clusterspace._jit import JIT, cache_dir
from clusterspace.clusters import plugins, user
from clusterspace.console import CompileNotice
from clusterspace.errors import PluginError
from clusterspace.io.missions import load_mission, mission_to_dict, parse_mission
from helpers import PLUGIN, assert_promise, fresh_plugins, invoke, write_plugin

MISSION = """
name: {name}_escort
duration: 20
{plugins}cluster: {name}
robots:
  initial_poses: [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
target:
  position: [0.0, 0.0]
avoidance:
  target: null
mission:
  type: escort
  shape: {{d: 2.0}}
"""


def write_mission(folder: Path, plugins_line: str | None, name: str = "plugin_pair",
                  file: str = "mission.yaml") -> Path:
    path = folder / file
    text = MISSION.format(name=name, plugins="" if plugins_line is None else f"plugins: {plugins_line}\n")
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(autouse=True)
def forget(tmp_path: Path) -> Iterator[None]:
    """Every test starts without the plugins of the others (registry and imported modules)."""
    with fresh_plugins(tmp_path):
        yield


@pytest.fixture
def mission(tmp_path: Path) -> Path:
    """A mission in tmp/missions/ whose plugin lies in tmp/plugins/, named relative to the mission file."""
    write_plugin(tmp_path / "plugins")
    (tmp_path / "missions").mkdir()
    return write_mission(tmp_path / "missions", "[../plugins/pair_plugin.py]")


# -- in process -------------------------------------------------------------------------------------------

def test_validate_run_and_batch_use_the_missions_plugin(mission: Path, tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    assert "plugin_pair" not in cs.clusters.available()
    status, out, err = invoke(["validate", str(mission)], capsys, seconds=300)
    assert (status, err) == (0, "")
    assert out == f"{mission}: ok (escort mission 'plugin_pair_escort', plugin_pair, 2 robots, 20 s)\n"
    assert cs.cluster("plugin_pair") is user.registered()["plugin_pair"]
    status, out, err = invoke(["run", str(mission), "--duration", "2", "--no-plots", "--out",
                               str(tmp_path / "run")], capsys, seconds=300)
    assert (status, err) == (0, "")
    assert "mission plugin_pair_escort (plugin_pair, seed 0)" in out
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["duration"] == pytest.approx(2.0)
    status, out, err = invoke(["batch", str(mission), "--seeds", "2", "--duration", "2", "--out",
                               str(tmp_path / "batch")], capsys, seconds=300)
    assert (status, err) == (0, "")
    assert "batch plugin_pair_escort: 2 episodes" in out


def test_the_mission_carries_its_plugins_as_absolute_paths(mission: Path, tmp_path: Path) -> None:
    loaded = load_mission(mission)
    plugin = str((tmp_path / "plugins" / "pair_plugin.py").resolve())
    assert loaded.plugins == (plugin,)
    data = mission_to_dict(loaded)
    assert data["plugins"] == [plugin]
    elsewhere = "elsewhere/mission.yaml"   # absolute: they load from anywhere
    assert parse_mission(data, elsewhere) == loaded.replace(source=elsewhere)


def test_the_plugin_flag_serves_a_mission_without_plugins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    write_plugin(tmp_path / "plugins")
    mission = write_mission(tmp_path, None)
    status, _, err = invoke(["validate", str(mission)], capsys)
    assert status == 2
    assert_promise(status, err, f"{mission}: cluster: expected one of the clusters")
    monkeypatch.chdir(tmp_path)   # --plugin is relative to the current folder
    for argv in (["validate", str(mission)],
                 ["run", str(mission), "--duration", "1", "--no-plots", "--out", str(tmp_path / "run")],
                 ["batch", str(mission), "--seeds", "1", "--duration", "1", "--out", str(tmp_path / "b")],
                 ["kinematics", "--cluster-name", "plugin_pair", "--cluster", "1,2,0,0,0,2"]):
        status, out, err = invoke([*argv, "--plugin", "plugins/pair_plugin.py"], capsys, seconds=300)
        assert (status, err) == (0, ""), argv
    assert "cluster plugin_pair (2 robots)" in out
    # A mission read with the flag's plugins carries them after its own, as absolute paths.
    plugin = str((tmp_path / "plugins" / "pair_plugin.py").resolve())
    assert load_mission(mission, plugins=["plugins/pair_plugin.py"]).plugins == (plugin,)


def test_a_plugin_module_on_the_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    package = tmp_path / "site" / "my_robots"
    write_plugin(package, file="clusters.py")
    (package / "__init__.py").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    mission = write_mission(tmp_path, "[my_robots.clusters]")
    status, _, err = invoke(["validate", str(mission)], capsys, seconds=300)
    assert (status, err) == (0, "")
    assert load_mission(mission).plugins == ("my_robots.clusters",)


def test_live_commands_take_the_plugin_before_the_mission(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    """bridge, fleet and pilot read the mission (with the flag's plugin) before anything live starts: each
    stops at its next check, past the mission; a missing plugin stops it first."""
    plugin = str(write_plugin(tmp_path / "plugins"))
    mission = str(write_mission(tmp_path, None))
    cases = [(["bridge", mission, "--robots", str(tmp_path / "none.yaml")], "none.yaml"),
             (["fleet", mission, "--robots", "7"], "--robots"),
             (["pilot", mission, "--port", "0", "--no-browser", "--mode", "bogus"], "bogus")]
    for argv, place in cases:
        status, _, err = invoke([*argv, "--plugin", plugin], capsys, seconds=300)
        assert status == 2, (argv, err)
        assert_promise(status, err, place)
        assert ": cluster: " not in err, err
        status, _, err = invoke([*argv, "--plugin", str(tmp_path / "nope.py")], capsys)
        assert status == 2
        assert err == (f"clusterspace: error: --plugin: expected {plugins.EXPECTED}, got "
                       f"'{tmp_path / 'nope.py'}' (no such file: {tmp_path / 'nope.py'})\n")


def test_replay_imports_no_plugin_of_the_log(mission: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    status, _, _ = invoke(["run", str(mission), "--duration", "1", "--no-plots", "--out",
                           str(tmp_path / "run")], capsys, seconds=300)
    assert status == 0
    log = tmp_path / "run" / "run.mcap"
    plugin = str((tmp_path / "plugins" / "pair_plugin.py").resolve())
    user.unregister_cluster("plugin_pair")
    for name in [m for m in sys.modules if m.startswith("clusterspace_plugin_pair_plugin")]:
        del sys.modules[name]
    status, _, err = invoke(["replay", str(log), "--out", str(tmp_path / "r1")], capsys)
    assert status == 2
    assert_promise(status, err, "cluster: expected one of the clusters")
    assert f"(the run imported the plugins ['{plugin}']; replaying its log imports no code: give them " \
           "with --plugin)" in err
    assert "plugin_pair" not in user.registered()
    status, out, err = invoke(["replay", str(log), "--out", str(tmp_path / "r2"), "--plugin", plugin],
                              capsys, seconds=300)
    assert (status, err) == (0, "")
    assert "re-created" in out


# -- what goes wrong: one line, exit 2, naming the file and the key or the flag ---------------------------

BAD_CODE = "import sympy\n\nvalue = undefined_name + 1\n"


@pytest.mark.parametrize(("line", "files", "expected"), [
    ("[nope.py]", {}, "plugins[0]: expected {what}, got 'nope.py' (no such file: {tmp}/nope.py)"),
    ("[ok.py, sub/nope.py]", {"ok.py": ""},
     "plugins[1]: expected {what}, got 'sub/nope.py' (no such file: {tmp}/sub/nope.py)"),
    ("[no_such_module_at_all]", {},
     "plugins[0]: expected {what}, got 'no_such_module_at_all' (no module of that name)"),
    ("[no_such_package.clusters]", {},
     "plugins[0]: expected {what}, got 'no_such_package.clusters' (no module of that name)"),
    ("['two words']", {},
     "plugins[0]: expected {what}, got 'two words' (neither a path to a .py file nor a module name)"),
    ("[bad.py]", {"bad.py": BAD_CODE},
     "plugins[0]: 'bad.py' failed (line 3): NameError: name 'undefined_name' is not defined"),
    ("[exits.py]", {"exits.py": "import sys\nsys.exit(3)\n"},
     "plugins[0]: 'exits.py' failed (line 2): SystemExit: 3"),
    ("[raises.py]", {"raises.py": "raise SystemError('first line\\nsecond line')\n"},
     "plugins[0]: 'raises.py' failed (line 1): SystemError: first line"),
    ("bad.py", {"bad.py": BAD_CODE},
     "plugins: expected a list of Python files (relative to the mission file) and module names that "
     "register clusters, got 'bad.py'"),
    ("[[x.py]]", {}, "plugins[0]: expected a string, got ['x.py']"),
    ("[empty.py]", {"empty.py": "# registers nothing\n"},
     "cluster: expected one of the clusters {known}, got 'plugin_pair'"),
])
def test_a_bad_plugin_is_one_line_naming_the_file_and_key(tmp_path: Path, line: str, files: dict[str, str],
                                                         expected: str,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    mission = write_mission(tmp_path, line)
    status, _, err = invoke(["validate", str(mission)], capsys)
    known = ", ".join(cs.clusters.available())
    assert status == 2
    assert err == "clusterspace: error: " + f"{mission}: " + expected.format(
        what=plugins.EXPECTED, tmp=tmp_path, known=known) + "\n"


def test_threads_that_ask_for_the_cluster_at_once_wait_for_its_plugin(tmp_path: Path) -> None:
    """A batch's worker steps chunks on threads: while one imports the mission's plugin (slowly here), the
    others wait for it rather than find it half imported and its cluster unknown."""
    write_plugin(tmp_path, extra="")
    text = (tmp_path / "pair_plugin.py").read_text()
    (tmp_path / "pair_plugin.py").write_text("import time\ntime.sleep(0.5)\n" + text)
    mission = load_mission(write_mission(tmp_path, "[pair_plugin.py]"))
    user.unregister_cluster("plugin_pair")   # as in a new process, which has only the mission
    for name in [m for m in sys.modules if m.startswith("clusterspace_plugin_pair_plugin")]:
        del sys.modules[name]
    with ThreadPoolExecutor(4) as pool:
        found = list(pool.map(lambda _: mission.definition(), range(4)))
    assert all(d is user.registered()["plugin_pair"] for d in found)


def test_a_plugin_that_fails_is_not_left_half_imported(tmp_path: Path) -> None:
    (tmp_path / "bad.py").write_text(BAD_CODE)
    for _ in range(2):   # the second attempt runs it again, and fails the same way
        with pytest.raises(PluginError, match=r"^'bad\.py' failed \(line 3\): NameError"):
            plugins.load("bad.py", tmp_path)
    assert not [m for m in sys.modules if m.startswith("clusterspace_plugin_bad_")]


def test_the_plugin_flag_that_fails_names_the_flag(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bad.py").write_text(BAD_CODE)
    for argv in (["kinematics", "--poses", "0,0,0;1,0,0;0,1,0"], ["validate", "escort"], ["run", "escort"],
                 ["batch", "escort", "--seeds", "1"], ["replay", str(tmp_path / "run.mcap")]):
        status, _, err = invoke([*argv, "--plugin", str(tmp_path / "bad.py")], capsys)
        assert status == 2
        assert err == (f"clusterspace: error: --plugin: '{tmp_path / 'bad.py'}' failed (line 3): NameError: "
                       "name 'undefined_name' is not defined\n"), argv


def test_a_mission_built_in_python_loads_its_plugins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    write_plugin(tmp_path)
    base = parse_mission(MISSION.format(name="pair", plugins=""))   # the built-in pair: the same shape
    monkeypatch.chdir(tmp_path)
    mission = base.replace(plugins=["pair_plugin.py"], cluster="plugin_pair")
    assert mission.plugins == (str((tmp_path / "pair_plugin.py").resolve()),)
    assert mission.definition() is user.registered()["plugin_pair"]
    with pytest.raises(PluginError, match=r"^plugins\[0\]: expected .*, got 'nope\.py'"):
        base.replace(plugins=("nope.py",))
    with pytest.raises(ValueError, match=r"^plugins: expected a list of Python files and module names"):
        base.replace(plugins="pair_plugin.py")


# -- entry points of installed packages ------------------------------------------------------------------

def install_entry_points(site: Path, lines: str, module: str = "", dist: str = "ep_clusters") -> None:
    """A distribution ``dist`` 1.0 in ``site`` (put on sys.path by the caller) with these entry points in
    the group of clusters, and the module ``ep_clusters_mod``."""
    info = site / f"{dist}-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[{plugins.GROUP}]\n{lines}")
    if module:
        (site / "ep_clusters_mod.py").write_text(module)


#: The plugin as a module whose function ``pair()`` returns the definition (registering nothing).
EP_MODULE = PLUGIN.replace("user.register_cluster(user.define_cluster(",
                           "def pair():\n    return (user.define_cluster(")


def test_an_entry_point_is_loaded_when_its_name_is_asked_for(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    module = EP_MODULE.format(name="ep_pair", tag="") + "\n\nBROKEN = 1\n\n\ndef fails():\n    return 1 / 0\n"
    install_entry_points(tmp_path, "ep_pair = ep_clusters_mod:pair\nep_broken = ep_clusters_mod:BROKEN\n"
                                   "ep_fails = ep_clusters_mod:fails\nep_missing = no_such_mod:pair\n",
                         module)
    monkeypatch.syspath_prepend(str(tmp_path))
    with fresh_plugins(tmp_path):
        assert {"ep_pair", "ep_broken", "ep_fails", "ep_missing"} <= set(cs.clusters.available())
        assert "ep_clusters_mod" not in sys.modules            # listed, not imported
        assert "ep_pair" not in user.registered()
        status, _, err = invoke(["kinematics", "--cluster-name", "ep_pair", "--cluster", "0,0,0,0,0,2"],
                                  capsys, seconds=300)
        assert (status, err) == (0, "")
        definition = user.registered()["ep_pair"]
        assert cs.cluster("ep_pair") is definition
        mission = write_mission(tmp_path, None, name="ep_pair")   # no plugins: the entry point serves it
        assert load_mission(mission).definition() is definition
        dist = "ep_clusters 1.0"
        line = module.splitlines().index("    return 1 / 0") + 1
        for name, why in (
                ("ep_broken", "expected a cluster definition named 'ep_broken' or a function that returns "
                              "one, got int"),
                ("ep_fails", f"failed (line {line}): ZeroDivisionError: division by zero"),
                ("ep_missing", "failed: ModuleNotFoundError: No module named 'no_such_mod'")):
            value = {"ep_broken": "ep_clusters_mod:BROKEN", "ep_fails": "ep_clusters_mod:fails",
                     "ep_missing": "no_such_mod:pair"}[name]
            message = (f"cluster {name!r} of the entry point {name} = {value} of {dist} "
                       f"({plugins.GROUP}){':' if why.startswith('expected') else ''} {why}")
            with pytest.raises(PluginError) as info:
                cs.cluster(name)
            assert str(info.value) == message
            status, _, err = invoke(["kinematics", "--cluster-name", name, "--poses", "0,0,0;1,0,0"], capsys)
            assert (status, err) == (2, f"clusterspace: error: {message}\n")
            other = write_mission(tmp_path, None, name=name, file=f"{name}.yaml")
            status, _, err = invoke(["validate", str(other)], capsys)
            assert (status, err) == (2, f"clusterspace: error: {other}: cluster: {message}\n")


def test_an_entry_point_to_a_definition_and_one_name_given_twice(tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    module = EP_MODULE.format(name="ep_value", tag="") + "\n\nVALUE = pair()\n"
    install_entry_points(tmp_path, "ep_value = ep_clusters_mod:VALUE\nep_twice = ep_clusters_mod:VALUE\n",
                         module)
    other = tmp_path / "other"
    install_entry_points(other, "ep_twice = ep_clusters_mod:pair\n", dist="ep_other")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.syspath_prepend(str(other))
    with fresh_plugins(tmp_path):
        assert cs.cluster("ep_value").name == "ep_value"
        with pytest.raises(PluginError, match=r"^cluster 'ep_twice': more than one installed package "
                                              r"provides it: the entry point ep_twice = "):
            cs.cluster("ep_twice")


# -- across processes: registration, and the kernels compiled once -----------------------------------------

def test_a_new_process_registers_the_plugin_and_reuses_its_kernels(tmp_path: Path) -> None:
    """The first process derives and compiles the plugin's cluster and says so; the second (another
    command) imports the plugin, loads the module and numba's cache, and says nothing."""
    tag = f", {uuid.uuid4().hex}"   # new expressions: a module this test has not compiled before
    write_plugin(tmp_path / "plugins", tag=tag)
    mission = write_mission(tmp_path, "[plugins/pair_plugin.py]")
    modules = cache_dir() / "user_clusters"

    def ours() -> list[Path]:
        return [p for p in modules.glob("*.py") if tag in p.read_text()] if modules.is_dir() else []

    def command(*argv: str) -> str:
        done = subprocess.run([sys.executable, "-m", "clusterspace", *argv], capture_output=True, text=True,
                              timeout=900, check=False, cwd=tmp_path, env={**os.environ, "CI": "1"})
        assert done.returncode == 0, done.stderr
        return done.stderr

    assert ours() == []
    first = command("run", str(mission), "--duration", "1", "--no-plots", "--out", "run")
    (module,) = ours()
    written = module.stat().st_mtime_ns
    if JIT:
        notice = ("clusterspace: compiling the kernels of the user cluster 'plugin_pair' (once; a few "
                  "seconds) ...")
        assert notice in first.splitlines()
        assert all(re.match(r"clusterspace: compiling the ", line) for line in first.splitlines()), first
    second = command("batch", str(mission), "--seeds", "2", "--duration", "1", "--out", "batch")
    assert second == ""
    assert ours() == [module]
    assert module.stat().st_mtime_ns == written
    assert (tmp_path / "run" / "metrics.json").is_file()
    assert (tmp_path / "batch" / "summary.json").is_file()


@pytest.mark.skipif(not JIT, reason="nothing compiles without JIT")
def test_the_notice_of_a_user_clusters_compile_is_said_once(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    tag = f", {uuid.uuid4().hex}"
    plugin = write_plugin(tmp_path, name="notice_pair", tag=tag)
    notice = CompileNotice()
    with notice.watching():
        plugins.load(str(plugin))
    assert capsys.readouterr().err == ("clusterspace: compiling the kernels of the user cluster "
                                       "'notice_pair' (once; a few seconds) ...\n")
    user.unregister_cluster("notice_pair")
    for name in [m for m in sys.modules if m.startswith("clusterspace_plugin_")]:
        del sys.modules[name]
    with notice.watching():
        plugins.load(str(plugin))    # compiled: in this process's cache and on disk
    assert capsys.readouterr().err == ""
