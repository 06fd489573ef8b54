"""Native-module imports: a missing shared library is one line naming it and its fix."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from helpers import REPO, make_toy_asset, write_config

from pipeline import jit
from pipeline.app import cli
from pipeline.errors import RenderError

LOADER_MESSAGE = "libatomic.so.1: cannot open shared object file: No such file or directory"


def dr_jit_name_error() -> NameError:
    """What ``import drjit`` raises without libatomic: Dr.Jit's own except clause
    refers to an unbound name, so the loader's ImportError is only the context."""
    try:
        try:
            raise ImportError(LOADER_MESSAGE)
        except ImportError:
            raise NameError("name '_drjit_ext' is not defined") from None
    except NameError as exc:
        exc.__suppress_context__ = False
        exc.__context__ = ImportError(LOADER_MESSAGE)
        return exc


@pytest.fixture
def failing_import(monkeypatch):
    """Make ``jit.import_native(name)`` meet a given import exception (the real module
    stays loaded: re-importing a native extension in one process is not safe)."""
    real_import = jit.importlib.import_module

    def arrange(name: str, error: BaseException) -> None:
        def fake(module: str, *args, **kwargs):
            if module == name:
                raise error
            return real_import(module, *args, **kwargs)

        monkeypatch.setattr(jit.importlib, "import_module", fake)

    return arrange


@pytest.mark.parametrize(
    "error",
    [ImportError(LOADER_MESSAGE), dr_jit_name_error()],
    ids=["ImportError", "NameError"],
)
def test_missing_libatomic_names_library_package_and_command(failing_import, error):
    failing_import("drjit", error)
    with pytest.raises(RenderError) as caught:
        jit.import_native("drjit")
    message = str(caught.value)
    assert "\n" not in message and caught.value.exit_code == 4
    assert "libatomic.so.1 is missing" in message
    assert "apt-get install libatomic1" in message and "bash scripts/setup.sh" in message


def test_missing_library_found_by_loading_the_package_files(tmp_path, monkeypatch):
    """With no loader message in the chain, the package's own .so files are loaded to
    ask the loader which library is missing."""
    package = tmp_path / "fakepkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "libbroken.so").write_bytes(b"not an ELF file")
    monkeypatch.syspath_prepend(str(tmp_path))

    def cdll(path):
        raise OSError(f"{path}: libgomp.so.1: cannot open shared object file: No such file")

    monkeypatch.setattr(jit.ctypes, "CDLL", cdll)
    assert jit.missing_library(NameError("x"), "fakepkg") == "libgomp.so.1"
    line = jit.import_failure("fakepkg", NameError("x"))
    assert "libgomp.so.1 is missing" in line and "apt-get install libgomp1" in line


def test_uninstalled_and_other_import_failures_are_one_line(failing_import):
    missing = ModuleNotFoundError("No module named 'mitsuba'", name="mitsuba")
    assert "'mitsuba' is not installed" in jit.import_failure("mitsuba", missing)
    failing_import("mitsuba", ImportError("undefined symbol: foo\n  more detail"))
    with pytest.raises(RenderError, match=r"cannot load mitsuba: undefined symbol: foo more"):
        jit.import_native("mitsuba")


def test_cli_exits_4_with_one_line_when_drjit_cannot_load(tmp_path, failing_import, capsys):
    config = write_config(
        tmp_path, asset=str(make_toy_asset(tmp_path / "asset")), root=str(tmp_path / "out")
    )
    failing_import("drjit", dr_jit_name_error())
    assert cli.main([str(config), "--dry-run"]) == 4
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("run-pipeline: cannot load drjit:")
    assert "apt-get install libatomic1" in err[0]
    assert not (tmp_path / "out").exists()


def test_real_missing_library_in_a_subprocess(tmp_path):
    """A real loader failure: a package whose extension links a library that does
    not exist. Built only where a C compiler is present."""
    import shutil

    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler to build a library with a missing dependency")
    dep = tmp_path / "libmimikagone.so.1"
    (tmp_path / "gone.c").write_text("int gone(void) { return 1; }\n")
    (tmp_path / "ext.c").write_text("int gone(void);\nint PyInit_ext(void) { return gone(); }\n")
    package = tmp_path / "pkg" / "nativepkg"
    package.mkdir(parents=True)
    subprocess.run(
        [compiler, "-shared", "-fPIC", "-o", str(dep), "-Wl,-soname,libmimikagone.so.1",
         str(tmp_path / "gone.c")], check=True,
    )  # fmt: skip
    subprocess.run(
        [compiler, "-shared", "-fPIC", "-o", str(package / "ext.cpython-311-x86_64-linux-gnu.so"),
         str(tmp_path / "ext.c"), str(dep)], check=True,
    )  # fmt: skip
    (package / "__init__.py").write_text("from . import ext\n")
    dep.unlink()  # now the extension's dependency is missing, as libatomic is on a bare root
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); from pipeline import jit\n"
        "try:\n    jit.import_native('nativepkg')\n"
        "except jit.RenderError as e:\n    print(e)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "pkg")],
        capture_output=True, text=True, cwd=REPO, timeout=60,
    )  # fmt: skip
    assert "cannot load nativepkg: the shared library libmimikagone.so.1 is missing" in (
        result.stdout
    ), result.stdout + result.stderr


PROBE_IN_A_FRESH_PROCESS = """
import json, sys
from pipeline import jit
variants = jit.mitsuba_variants()
jit.probe_native("mitsuba")
jit.probe_native("OpenEXR")
print(json.dumps({"variants": variants, "imported": "mitsuba" in sys.modules}))
"""


def test_variants_and_probe_need_no_mitsuba_import():
    """Read from the installed package, the variant list is Mitsuba's own, and neither it
    nor the probes import Mitsuba (or OpenEXR)."""
    import json

    import mitsuba as mi

    done = subprocess.run(
        [sys.executable, "-c", PROBE_IN_A_FRESH_PROCESS], capture_output=True, text=True,
        cwd=REPO, timeout=120, check=True,
    )  # fmt: skip
    fresh = json.loads(done.stdout)
    assert fresh["imported"] is False
    assert set(fresh["variants"]) == set(mi.variants()) and "llvm_ad_rgb" in fresh["variants"]
    assert set(jit.mitsuba_variants()) == set(mi.variants())  # and once it is imported


def test_probe_names_a_missing_package_or_library(tmp_path, monkeypatch):
    with pytest.raises(RenderError, match="the Python package 'nopkg' is not installed"):
        jit.probe_native("nopkg")
    package = tmp_path / "fakemitsuba"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "libmitsuba.so").write_bytes(b"not an ELF file")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(jit.PROBE_LIBRARIES, "fakemitsuba", "libmitsuba.so")

    def cdll(path):
        raise OSError(f"{path}: libgomp.so.1: cannot open shared object file: No such file")

    monkeypatch.setattr(jit.ctypes, "CDLL", cdll)
    with pytest.raises(RenderError, match="libgomp.so.1 is missing.*apt-get install libgomp1"):
        jit.probe_native("fakemitsuba")


DRY_RUN_IN_A_FRESH_PROCESS = """
import sys
from pipeline.app import cli
code = cli.main(sys.argv[1:])
print(code, sorted(m for m in ("mitsuba", "OpenEXR", "trimesh") if m in sys.modules))
"""


def test_dry_run_on_a_warm_cache_imports_no_mitsuba_nor_the_mesh_parser(tmp_path):
    config = write_config(
        tmp_path, asset=str(make_toy_asset(tmp_path / "asset")), root=str(tmp_path / "out")
    )
    # A cache folder of its own: the session's may hold this toy asset's meshes already.
    env = {**os.environ, "MIMIKA_CACHE_DIR": str(tmp_path / "cache")}
    runs = []
    for _ in range(2):  # the first fills the rig cache (it parses the OBJ files)
        done = subprocess.run(
            [sys.executable, "-c", DRY_RUN_IN_A_FRESH_PROCESS, str(config), "--dry-run"],
            capture_output=True, text=True, cwd=REPO, timeout=120, env=env,
        )  # fmt: skip
        assert "5 frame(s) selected, 5 to render" in done.stderr, done.stderr
        runs.append(done.stdout.split(maxsplit=1))
    assert runs[0] == ["0", "['trimesh']\n"] and runs[1] == ["0", "[]\n"]
    assert not (tmp_path / "out").exists()
