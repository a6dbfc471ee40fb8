"""The package is layered: no import cycle, and private cores never reach up to the API.

Every module of ``lattice_control/`` is parsed with :mod:`ast` (nothing is imported), and
every import of a module of the package is an edge, at module level or deferred into a
function body alike (a deferred import that closes a cycle is a cycle all the same).
The rules:

- the full import graph is acyclic;
- no module imports a leading-underscore name from a public module (private core modules
  themselves are imported by design);
- a private core module (``_name.py``) imports only other private core modules and
  ``exceptions``;
- imports of the package deferred into function bodies exist only at the top, in ``cli``
  and ``__main__`` (elsewhere only optional or heavy third-party packages are deferred).
"""

import ast
import pathlib

import pytest

PACKAGE = 'lattice_control'
ROOT = pathlib.Path(__file__).resolve().parents[1] / PACKAGE
#: Public modules that private cores may import (the errors every layer raises).
CORE_MAY_IMPORT = {'exceptions'}
#: The top of the package, where a deferred import of the package is allowed.
TOP = {'cli', '__main__'}


def is_core(module):
    """``_name`` is a private core module; ``__init__`` and ``__main__`` are not."""
    return module.startswith('_') and not module.startswith('__')


def is_private_name(name):
    return name.startswith('_') and not (name.startswith('__') and name.endswith('__'))


def import_edges(sources):
    """Every import of a package module in `sources` (module name -> source text).

    Returns a list of ``(importer, imported, names, line, deferred)``: `names` are the names
    taken from `imported` (empty for ``import package.module``), `deferred` is True for an
    import inside a function or class body.  ``from . import x`` imports the module ``x``
    when there is one, else the name ``x`` from the package (``__init__``).
    """
    modules = set(sources)
    edges = []
    for importer, text in sources.items():
        tree = ast.parse(text, filename=f"{importer}.py")
        in_function = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                in_function.update(id(inner) for inner in ast.walk(node) if inner is not node)
        for node in ast.walk(tree):
            deferred = id(node) in in_function
            if isinstance(node, ast.ImportFrom):
                if node.level == 1:
                    parts = (node.module or '').split('.')
                elif node.level == 0 and (node.module or '').split('.')[0] == PACKAGE:
                    parts = node.module.split('.')[1:]
                else:
                    continue
                if parts and parts[0]:
                    edges.append((importer, parts[0], [a.name for a in node.names],
                                  node.lineno, deferred))
                    continue
                names = []
                for alias in node.names:
                    if alias.name in modules:
                        edges.append((importer, alias.name, [], node.lineno, deferred))
                    else:
                        names.append(alias.name)
                if names:
                    edges.append((importer, '__init__', names, node.lineno, deferred))
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    parts = alias.name.split('.')
                    if parts[0] == PACKAGE:
                        edges.append((importer, parts[1] if len(parts) > 1 else '__init__',
                                      [], node.lineno, deferred))
    return [edge for edge in edges if edge[1] in modules and edge[1] != edge[0]]


def find_cycles(edges):
    """The cycles of the import graph, one per strongly connected component, each as a list
    of ``(importer, imported, line, deferred)`` edges; empty when the graph is acyclic."""
    graph = {}
    for importer, imported, _, line, deferred in edges:
        graph.setdefault(importer, {}).setdefault(imported, (line, deferred))
        graph.setdefault(imported, {})
    # Tarjan's strongly connected components (iterative: no recursion limit to meet).
    index, low, on_stack, stack, components, counter = {}, {}, set(), [], [], [0]
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter[0]
        counter[0] += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, successors = work[-1]
            advanced = False
            for successor in successors:
                if successor not in index:
                    index[successor] = low[successor] = counter[0]
                    counter[0] += 1
                    stack.append(successor)
                    on_stack.add(successor)
                    work.append((successor, iter(sorted(graph[successor]))))
                    advanced = True
                    break
                if successor in on_stack:
                    low[node] = min(low[node], index[successor])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    components.append(set(component))
    cycles = []
    for component in components:
        # One concrete cycle through the component: walk inside it until a module repeats.
        path, node = [], min(component)
        seen = {}
        while node not in seen:
            seen[node] = len(path)
            successor = min(m for m in graph[node] if m in component)
            path.append((node, successor) + graph[node][successor])
            node = successor
        cycles.append(path[seen[node]:])
    return cycles


def describe_cycle(cycle):
    return ' -> '.join(f"{importer} (line {line}{', deferred' if deferred else ''})"
                       for importer, _, line, deferred in cycle) + f" -> {cycle[0][0]}"


def private_names_from_public(edges):
    return [f"{importer} imports {', '.join(n for n in names if is_private_name(n))} from "
            f"the public module {imported} (line {line})"
            for importer, imported, names, line, _ in edges
            if not is_core(imported) and any(is_private_name(n) for n in names)]


def cores_importing_public(edges):
    return [f"private core {importer} imports the public module {imported} (line {line}"
            f"{', deferred' if deferred else ''})"
            for importer, imported, _, line, deferred in edges
            if is_core(importer) and not is_core(imported)
            and imported not in CORE_MAY_IMPORT]


def deferred_package_imports(edges):
    return [f"{importer} defers its import of {imported} into a function (line {line})"
            for importer, imported, _, line, deferred in edges
            if deferred and importer not in TOP]


@pytest.fixture(scope='module')
def package_edges():
    sources = {path.stem: path.read_text(encoding='utf-8') for path in ROOT.glob('*.py')}
    assert 'formation' in sources and '_resolve' in sources, sources.keys()
    return import_edges(sources)


def test_no_import_cycle(package_edges):
    cycles = find_cycles(package_edges)
    assert not cycles, "import cycles:\n" + '\n'.join(map(describe_cycle, cycles))


def test_no_private_name_from_a_public_module(package_edges):
    found = private_names_from_public(package_edges)
    assert not found, '\n'.join(found)


def test_private_cores_import_only_cores_and_exceptions(package_edges):
    found = cores_importing_public(package_edges)
    assert not found, '\n'.join(found)


def test_package_imports_are_deferred_only_at_the_top(package_edges):
    found = deferred_package_imports(package_edges)
    assert not found, '\n'.join(found)


def test_public_names_resolve_where_they_are_documented(package_edges):
    """Every name of a public module's ``__all__`` is there (re-exported from its core), and
    the package namespace holds the same objects for the modules it star-imports."""
    import importlib

    import lattice_control
    starred = {imported for importer, imported, names, _, _ in package_edges
               if importer == '__init__' and names == ['*']}
    assert {'formation', 'statesp', 'gains', 'lattice'} <= starred
    for path in sorted(ROOT.glob('*.py')):
        if is_core(path.stem) or path.stem.startswith('__'):
            continue
        module = importlib.import_module(f"{PACKAGE}.{path.stem}")
        for name in module.__all__:
            value = getattr(module, name)
            if path.stem in starred:
                assert getattr(lattice_control, name) is value, (path.stem, name)


# -- the checks themselves fail where they should ------------------------------------------
FAULTY = {
    # A deferred import closing a cycle a -> b -> a, and a core borrowing from the API.
    'a': "from .b import helper\n",
    'b': "def helper():\n    from .a import thing\n    return thing\n",
    '_core': "import numpy as np\nfrom . import exceptions, _other\nfrom .a import _secret\n",
    '_other': "from .exceptions import Error\n",
    'exceptions': "class Error(ValueError):\n    pass\n",
    'cli': "def main():\n    from lattice_control.a import run\n",
}


def test_checks_find_a_deferred_cycle_and_upward_imports():
    edges = import_edges(FAULTY)
    cycles = find_cycles(edges)
    assert len(cycles) == 1
    assert describe_cycle(cycles[0]) == "a (line 1) -> b (line 2, deferred) -> a"
    assert private_names_from_public(edges) == [
        "_core imports _secret from the public module a (line 3)"]
    assert cores_importing_public(edges) == [
        "private core _core imports the public module a (line 3)"]
    assert deferred_package_imports(edges) == [
        "b defers its import of a into a function (line 2)"]


def test_checks_pass_a_layered_package():
    layered = {name: text for name, text in FAULTY.items() if name not in ('b', '_core')}
    layered['b'] = ("try:\n    from . import _other\nexcept ImportError:\n    pass\n\n\n"
                    "def helper():\n    import matplotlib\n")
    layered['_core'] = "from . import exceptions, _other\n"
    edges = import_edges(layered)
    assert not find_cycles(edges)
    assert not private_names_from_public(edges)
    assert not cores_importing_public(edges)
    assert not deferred_package_imports(edges)
