"""The package's structure: an acyclic import graph, and a numerical core free of ROS."""

import ast
import graphlib
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = 'shaped_cmd_ros'
#: The ROS side: the nodes, the closed-loop harness and the tools that spin them. Every
#: other module is the core and must import without rclpy.
ROS_SIDE = ('shaped_cmd_ros.nodes', 'shaped_cmd_ros.harness', 'shaped_cmd_ros.cli.demo',
            'shaped_cmd_ros.cli.demo_workflow', 'shaped_cmd_ros.cli.demo_joystick',
            'shaped_cmd_ros.cli.identify_live', 'shaped_cmd_ros.cli.loop')


def modules() -> dict:
    """Return {module name: file path} for every module of the package."""
    found = {}
    for folder, _, files in os.walk(os.path.join(ROOT, PACKAGE)):
        for name in files:
            if name.endswith('.py'):
                rel = os.path.relpath(os.path.join(folder, name), ROOT)[:-3].split(os.sep)
                if rel[-1] == '__init__':
                    rel = rel[:-1]
                found['.'.join(rel)] = os.path.join(folder, name)
    return found


def imports(name: str, path: str, known) -> set:
    """Return the package modules that ``name`` imports anywhere in its file (lazily too)."""
    package = name if path.endswith('__init__.py') else name.rpartition('.')[0]
    out = set()
    for node in ast.walk(ast.parse(open(path, encoding='utf-8').read())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parts = package.split('.')[:len(package.split('.')) - node.level + 1]
                base = '.'.join(parts + ([base] if base else []))
            # ``from pkg import mod`` imports the submodule; ``from mod import f`` the module.
            targets = [f'{base}.{a.name}' if f'{base}.{a.name}' in known else base
                       for a in node.names]
        else:
            continue
        out.update(t for t in targets if t in known and t != name)
    return out


def test_the_import_graph_is_acyclic():
    known = modules()
    graph = {name: imports(name, path, known) for name, path in known.items()}
    assert graph['shaped_cmd_ros.planners.registry'], 'the graph reader found no imports'
    try:
        order = list(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as exc:
        pytest.fail(f'import cycle: {" -> ".join(exc.args[1])}')
    assert set(order) == set(known)


@pytest.mark.slow
def test_the_core_imports_without_rclpy():
    core = [m for m in modules() if not m.startswith(ROS_SIDE)]
    assert 'shaped_cmd_ros.stream' in core and 'shaped_cmd_ros.planners.registry' in core
    code = ('import importlib, sys\n'
            f'for m in {core!r}:\n'
            '    importlib.import_module(m)\n'
            "print(sorted(k for k in sys.modules if k.split('.')[0] == 'rclpy'))\n")
    env = dict(os.environ, PYTHONPATH=ROOT)
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == '[]'
