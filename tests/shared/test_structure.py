"""The project's structure: every command and bench is registered and imports, every service
starts through the one runner, runtime code never imports evaluation code."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

from shared.cli import BENCH_PARTS, COMMANDS, Cli, build_cli

REPO = Path(__file__).resolve().parents[2]
SERVICES = sorted(p.name for p in (REPO / "services").iterdir() if (p / "spec.py").exists())


@pytest.mark.parametrize("path", sorted(COMMANDS))
def test_every_command_module_registers_its_command(path):
    cli = Cli(only=path)
    importlib.import_module(COMMANDS[path][0]).register(cli)
    assert cli.registered == [path]


@pytest.mark.parametrize("part", sorted(BENCH_PARTS))
def test_every_bench_part_imports_and_has_its_entry_points(part):
    m = importlib.import_module(BENCH_PARTS[part][0])
    assert callable(m.add_arguments) and callable(m.run)


def test_help_lists_every_command_without_importing_them(capsys):
    cli = build_cli([])
    with pytest.raises(SystemExit):
        cli.parser.parse_args(["--help"])
    text = capsys.readouterr().out
    for path in COMMANDS:
        assert path.split()[0] in text


def test_the_services_are_the_seven():
    assert SERVICES == [
        "elevator_monitor",
        "hw_bridge",
        "map_mux",
        "nav",
        "people_tracker",
        "recorder",
        "task_planner",
    ]


@pytest.mark.parametrize("service", SERVICES)
def test_each_service_starts_through_the_runner(service):
    main = (REPO / "services" / service / "__main__.py").read_text()
    assert len(main.splitlines()) <= 25 and "run_service(SPEC)" in main
    spec = importlib.import_module(f"services.{service}.spec").SPEC
    assert spec.name == service
    cfg_module, _, cfg_class = spec.config.partition(":")
    assert isinstance(getattr(importlib.import_module(cfg_module), cfg_class), type)
    build_module, _, build = spec.build.partition(":")
    assert callable(getattr(importlib.import_module(build_module), build))


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def _runtime_modules():
    for path in sorted((REPO / "services").rglob("*.py")):
        if "bench" not in path.relative_to(REPO / "services").parts:
            yield path
    for path in sorted((REPO / "shared").rglob("*.py")):
        if "bench" not in path.relative_to(REPO / "shared").parts:
            yield path


def test_runtime_modules_never_import_evaluation_code():
    offenders = []
    for path in _runtime_modules():
        for mod in _imports(path):
            parts = mod.split(".")
            if mod.startswith("missions") or "bench" in parts[1:]:
                offenders.append(f"{path.relative_to(REPO)} imports {mod}")
    assert offenders == []


def test_no_service_imports_another_service():
    offenders = []
    for path in _runtime_modules():
        rel = path.relative_to(REPO).parts
        if rel[0] != "services":
            continue
        for mod in _imports(path):
            parts = mod.split(".")
            if parts[0] == "services" and len(parts) > 1 and parts[1] != rel[1]:
                offenders.append(f"{path.relative_to(REPO)} imports {mod}")
    assert offenders == []


@pytest.mark.parametrize("part", sorted(BENCH_PARTS))
def test_every_path_a_bench_module_names_exists(part):
    """Benches find their data from their own location: a move must not leave them pointing
    nowhere."""
    m = importlib.import_module(BENCH_PARTS[part][0])
    paths = {name: v for name, v in vars(m).items() if isinstance(v, Path)}
    assert all(p.exists() for p in paths.values()), paths


@pytest.mark.parametrize("service", SERVICES)
def test_a_services_readme_names_every_key_its_spec_declares(service):
    """The spec's ports are the one declaration (they make the access rules too): each key
    appears in the service's README, as its key expression or its ``keys.`` function."""
    import re

    from shared.ports import KINDS, resolve_key
    from shared.service import load_object

    spec = load_object(f"services.{service}.spec:SPEC")
    text = (REPO / "services" / service / "README.md").read_text()
    written = {re.sub(r"<[^>]+>", "*", m) for m in re.findall(r"`(liftnav/[^` ]*)", text)}
    missing = [
        f"{kind} {fn.__name__}"
        for kind in KINDS
        for fn in getattr(spec.ports, kind)
        if f"keys.{fn.__name__}(" not in text
        and resolve_key(fn, "ROBOT", "BLD").replace("ROBOT", "*").replace("BLD", "*") not in written
    ]
    assert not missing, f"services/{service}/README.md does not name: {', '.join(missing)}"


def test_no_function_is_longer_than_80_lines():
    """Long functions hide their steps (tests are left out: a scenario reads top down)."""
    offenders = []
    for top in ("shared", "services", "missions"):
        for path in sorted((REPO / top).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    length = node.end_lineno - node.lineno + 1
                    if length > 80:
                        offenders.append(
                            f"{path.relative_to(REPO)}:{node.lineno} {node.name} {length}"
                        )
    assert offenders == []
