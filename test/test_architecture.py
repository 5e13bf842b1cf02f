# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The layering rules of ``docs/architecture.md``, read from the code's import statements.

Every ``import`` and ``from ... import`` of the two packages counts, at module level or
inside a function (a lazy import is still a dependency), and so does a module named in a
string of a file that calls ``importlib.import_module`` (the transport backends, the CLI's
commands), so the graph is the code's; only imports under ``if TYPE_CHECKING:`` (type
hints, never run) do not. The
test fails when a module imports a layer its own may not, and when modules import each
other in a cycle.
"""

import ast
from pathlib import Path
import re

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('qrl_nav', 'sim_node')

# Layers, lowest first: the first pattern a module name matches gives its layer.
LAYERS = (
    ('errors', r'qrl_nav\.errors$'),
    ('mdp', r'qrl_nav\.mdp(\.|$)'),
    ('transport', r'qrl_nav\.transport(\.|$)'),
    ('bag', r'qrl_nav\.bag(\.|$)'),
    ('models', r'qrl_nav\.models(\.|$)'),
    ('mazes', r'sim_node\.mazes$'),
    ('render', r'qrl_nav\.render$'),
    ('nodes', r'(qrl_nav\.nodes(\.|$)|sim_node\.node$)'),
    ('sim', r'sim_node(\.|$)'),
    ('learner', r'qrl_nav\.learner(\.|$)'),
    ('results', r'qrl_nav\.results(\.|$)'),
    ('bench', r'qrl_nav\.bench(\.|$)'),
    ('app', r'qrl_nav(\.cli|\.demo|\.sweep(\..*)?)?$'),
)
# Which layers each layer may import (its own is always allowed).
ALLOWED = {
    'errors': set(),
    'mdp': {'errors'},
    'transport': {'errors'},
    'bag': {'errors', 'transport', 'render'},
    'models': {'errors', 'mdp'},
    'mazes': {'errors', 'mdp'},
    'render': {'mdp', 'mazes'},
    'sim': {'errors', 'mdp', 'mazes', 'render'},
    'learner': {'errors', 'mdp', 'models', 'mazes', 'sim', 'bag', 'transport', 'render'},
    'nodes': {'errors', 'mdp', 'models', 'mazes', 'sim', 'learner', 'bag', 'transport',
              'render'},
    'results': {'errors', 'mdp', 'learner', 'render', 'mazes'},
    'bench': {'errors', 'mdp', 'models', 'mazes', 'sim', 'learner', 'transport', 'render',
              'nodes'},
    'app': {'errors', 'mdp', 'models', 'mazes', 'sim', 'learner', 'bag', 'transport',
            'render', 'nodes', 'results', 'bench'},
}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def layer_of(name: str) -> str:
    for layer, pattern in LAYERS:
        if re.match(pattern, name):
            return layer
    raise AssertionError(f'{name} is in no layer of docs/architecture.md')


def imports_of(path: Path, modules: set[str]) -> set[str]:
    """Return the project modules that a file imports (absolute imports, any depth)."""
    found = set()
    package = module_name(path) if path.name == '__init__.py' else module_name(path.parent)
    tree = ast.parse(path.read_text(), str(path))
    # Imports under `if TYPE_CHECKING:` exist for type hints only, never at run time.
    typing_only = {id(inner) for node in ast.walk(tree) if isinstance(node, ast.If)
                   and 'TYPE_CHECKING' in ast.unparse(node.test)
                   for statement in node.body for inner in ast.walk(statement)}
    dynamic = 'import_module' in path.read_text()  # importlib: names in strings count
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if dynamic and isinstance(node, ast.Constant) and node.value in modules:
            found.add(node.value)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name in modules)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parts = package.split('.')[:len(package.split('.')) - node.level + 1]
                base = '.'.join(parts + ([base] if base else []))
            for alias in node.names:
                # 'from pkg import mod' imports the module; 'from mod import name' the module
                submodule = f'{base}.{alias.name}'
                target = submodule if submodule in modules else base
                if target in modules:
                    found.add(target)
    return found


def import_graph() -> dict[str, set[str]]:
    files = [path for package in PACKAGES for path in (ROOT / package).rglob('*.py')]
    modules = {module_name(path) for path in files}
    return {module_name(path): imports_of(path, modules) - {module_name(path)}
            for path in files}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """Return one import cycle as a list of modules, or None (depth-first search)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = 1
        stack.append(module)
        for target in sorted(graph.get(module, ())):
            if state.get(target) == 1:
                return stack[stack.index(target):] + [target]
            if target not in state and (cycle := visit(target)):
                return cycle
        stack.pop()
        state[module] = 2
        return None

    for module in sorted(graph):
        if module not in state and (cycle := visit(module)):
            return cycle
    return None


GRAPH = import_graph()


def test_every_module_has_a_layer():
    assert len(GRAPH) > 50
    for module in GRAPH:
        layer_of(module)


@pytest.mark.parametrize('module', sorted(GRAPH))
def test_imports_follow_the_layers(module):
    layer = layer_of(module)
    for target in GRAPH[module]:
        target_layer = layer_of(target)
        assert target_layer == layer or target_layer in ALLOWED[layer], (
            f'{module} ({layer}) imports {target} ({target_layer}); docs/architecture.md '
            f'lets {layer} import only {sorted(ALLOWED[layer])}')


def test_no_import_cycle():
    assert find_cycle(GRAPH) is None, ' -> '.join(find_cycle(GRAPH))


def test_only_render_and_the_results_figures_draw():
    """docs/architecture.md: plotting lives in `render` and `results.figures`."""
    drawing = set()
    for path in (path for package in PACKAGES for path in (ROOT / package).rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([alias.name for alias in node.names] if isinstance(node, ast.Import) else
                     [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            if any(name.split('.')[0] == 'matplotlib' for name in names):
                drawing.add(module_name(path))
    assert drawing == {'qrl_nav.render', 'qrl_nav.results.figures'}, sorted(drawing)


def test_the_checks_catch_a_broken_rule():
    """The rule and cycle checks fire on a graph that breaks them (they can fail)."""
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']
    assert find_cycle({'a': {'b'}, 'b': set()}) is None
    assert 'learner' not in ALLOWED['sim'] and 'nodes' not in ALLOWED['transport']
    assert layer_of('sim_node.env') == 'sim' and layer_of('sim_node.node') == 'nodes'
    assert layer_of('qrl_nav.nodes.agent_node') == 'nodes'


def test_architecture_doc_names_every_layer():
    text = (ROOT / 'docs' / 'architecture.md').read_text()
    for layer, _ in LAYERS:
        assert f'`{layer}`' in text, f'docs/architecture.md does not describe layer {layer}'
