"""gritpy as an installable package: python/pyproject.toml agrees with the code, a wheel
builds without network and holds the package and the ``gritpy`` console script, and (when
gritpy is pip-installed, e.g. in a venv) the installed script runs this working copy.

The venv install itself needs PyPI (build isolation, numpy etc.) and is not run here; see
README.md, "Python analysis", and scripts/check_gritpy_venv.sh."""

import ast
import email.parser
import importlib
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile

import pytest

import gritpy

PYDIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKGDIR = os.path.join(PYDIR, "gritpy")
TESTDIR = os.path.join(PYDIR, "tests")

# import name -> distribution name, where they differ
DIST_NAME = {"PIL": "Pillow"}
# imported but deliberately not declared: why
UNDECLARED = {"petsc4py": "optional: io.read_field_petsc only (Debian python3-petsc4py; "
                          "pip would build PETSc); test_io imports it in a test skipped without it"}


def _pyproject():
    try:
        import tomllib
    except ImportError:  # Python < 3.11: the [test] extra installs tomli
        tomllib = pytest.importorskip("tomli")
    with open(os.path.join(PYDIR, "pyproject.toml"), "rb") as fh:
        return tomllib.load(fh)


def _req_name(req):
    """'numpy>=1.24' -> 'numpy', "tomli>=1.1; python_version < '3.11'" -> 'tomli'."""
    name = req.split(";")[0]
    for sep in "<>=!~[ (":
        name = name.split(sep)[0]
    return name.strip().lower()


def _is_stdlib(name):
    if name in sys.builtin_module_names:
        return True
    names = getattr(sys, "stdlib_module_names", None)  # Python >= 3.10
    if names is not None:
        return name in names
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin in (None, "built-in", "frozen"):
        return spec is not None
    stdlib = os.path.realpath(sysconfig.get_paths()["stdlib"])
    origin = os.path.realpath(spec.origin)
    return origin.startswith(stdlib + os.sep) and "site-packages" not in origin and "dist-packages" not in origin


def _guarded_imports(tree):
    """Import statements inside 'try: ... except ImportError': optional by construction."""
    guarded = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try):
            caught = set()
            for h in node.handlers:
                types = h.type.elts if isinstance(h.type, ast.Tuple) else [h.type]
                caught |= {t.id for t in types if isinstance(t, ast.Name)}
            if caught & {"ImportError", "ModuleNotFoundError"}:
                guarded |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return guarded


def _third_party_imports(directory, local):
    """Top-level names of every absolute import (also inside functions) in directory/*.py,
    except those guarded by 'except ImportError'."""
    found = {}
    for fn in sorted(os.listdir(directory)):
        if not fn.endswith(".py"):
            continue
        with open(os.path.join(directory, fn)) as fh:
            tree = ast.parse(fh.read(), fn)
        guarded = _guarded_imports(tree)
        for node in ast.walk(tree):
            if id(node) in guarded:
                continue
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for n in names:
                top = n.split(".")[0]
                if top not in local and top != "__future__" and not _is_stdlib(top):
                    found.setdefault(top, set()).add(fn)
    return found


def test_pyproject_metadata():
    meta = _pyproject()
    p = meta["project"]
    assert p["name"] == "gritpy"
    assert p["requires-python"] == ">=3.9"
    assert meta["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "gritpy.__version__"}
    assert p["scripts"] == {"gritpy": "gritpy.cli:main"}
    assert set(p["optional-dependencies"]) == {"test"}
    assert meta["tool"]["setuptools"]["packages"] == ["gritpy"]


def test_console_script_target_is_the_cli():
    module, func = _pyproject()["project"]["scripts"]["gritpy"].split(":")
    main = getattr(importlib.import_module(module), func)
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    # the wrapper pip writes does sys.exit(main()): main must return the status
    assert main(["info", os.path.join(PYDIR, "does-not-exist.h5")]) == 2


def test_every_imported_package_is_declared_and_every_declared_one_imported():
    p = _pyproject()["project"]
    local = {"gritpy"}
    used = _third_party_imports(PKGDIR, local)
    declared = {_req_name(r) for r in p["dependencies"]}
    need = {DIST_NAME.get(m, m).lower(): files for m, files in used.items() if m not in UNDECLARED}
    undeclared = {d: sorted(need[d]) for d in set(need) - declared}
    assert undeclared == {}, f"imported by gritpy (these modules) but not in pyproject dependencies: {undeclared}"
    assert sorted(declared - set(need)) == [], "in pyproject dependencies but imported by no gritpy module"
    # the test suite's own imports: gritpy's dependencies or the [test] extra
    test_used = _third_party_imports(TESTDIR, local | {"conftest"})
    extra = {_req_name(r) for r in p["optional-dependencies"]["test"]}
    missing = {DIST_NAME.get(m, m).lower() for m in test_used if m not in UNDECLARED} - declared - extra
    assert sorted(missing) == [], f"imported by tests, declared nowhere: {missing}"


def test_wheel_builds_offline_with_the_package_and_the_script(tmp_path):
    """Build with setuptools' PEP 517 backend in this interpreter, no build isolation, so no
    network; in a copy, so that no gritpy.egg-info lands in the source tree."""
    pytest.importorskip("setuptools", minversion="64")
    pytest.importorskip("wheel")
    src = tmp_path / "src"
    shutil.copytree(PKGDIR, src / "gritpy", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(os.path.join(PYDIR, "pyproject.toml"), src)
    code = ("import sys, setuptools.build_meta as b; "
            "print(b.build_wheel(sys.argv[1]))")
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "dist")], cwd=src, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    wheel = tmp_path / "dist" / r.stdout.strip().splitlines()[-1]
    assert wheel.name.startswith(f"gritpy-{gritpy.__version__}-py3-none-any")
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        info = f"gritpy-{gritpy.__version__}.dist-info/"
        metadata = email.parser.Parser().parsestr(z.read(info + "METADATA").decode())
        entry_points = z.read(info + "entry_points.txt").decode()
    modules = {f"gritpy/{fn}" for fn in os.listdir(PKGDIR) if fn.endswith(".py")}
    assert {"gritpy/__init__.py", "gritpy/__main__.py", "gritpy/cli.py"} <= modules
    assert modules <= names
    assert not [n for n in names if n.startswith(("tests/", "benchmarks/"))]
    assert metadata["Name"] == "gritpy" and metadata["Version"] == gritpy.__version__
    assert metadata["Requires-Python"] == ">=3.9"
    requires = metadata.get_all("Requires-Dist")  # 'numpy>=1.24' or 'numpy (>=1.24)' (older setuptools)
    assert sorted(_req_name(r) for r in requires if "extra ==" not in r) == ["h5py", "matplotlib", "numpy",
                                                                             "pillow", "scipy"], requires
    assert metadata.get_all("Provides-Extra") == ["test"]
    assert "[console_scripts]\ngritpy = gritpy.cli:main" in entry_points


def _installed():
    """The installed gritpy distribution, if any. Not python/gritpy.egg-info: 'pip install -e'
    leaves that build record in the source tree, and python/ is on sys.path in the tests."""
    from importlib import metadata

    for dist in metadata.distributions(name="gritpy"):
        if os.path.realpath(str(dist.locate_file(""))) != os.path.realpath(PYDIR):
            return dist
    return None


@pytest.mark.skipif(_installed() is None, reason="gritpy not pip-installed here (PYTHONPATH use)")
def test_installed_console_script_runs_this_working_copy(tmp_path):
    dist = _installed()
    assert dist.version == gritpy.__version__
    scripts = [e for e in dist.entry_points if e.group == "console_scripts"]
    assert [(e.name, e.value) for e in scripts] == [("gritpy", "gritpy.cli:main")]
    exe = shutil.which("gritpy", path=os.path.dirname(sys.executable)) or shutil.which("gritpy")
    assert exe, "console script 'gritpy' not found next to the interpreter nor on PATH"
    # without PYTHONPATH, from elsewhere: the installed package must be this source tree
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([exe, "--version"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.strip() == f"gritpy {gritpy.__version__}"
    code = "import gritpy, os; print(os.path.dirname(os.path.realpath(gritpy.__file__)))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert r.stdout.strip() == os.path.realpath(PKGDIR), "installed gritpy is not this working copy (not -e?)"
