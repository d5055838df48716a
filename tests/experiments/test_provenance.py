"""The engine fingerprint covers every module whose code decides a configuration's numbers."""

import ast
import importlib.util
from pathlib import Path

from experiments.provenance import ENGINE_MODULES

ROOT = Path(__file__).resolve().parents[2]
# Infrastructure that decides no number: where numba keeps its cache.
NOT_NUMBERS = {"metrics.numba_cache"}


def project_imports(module: str) -> set[str]:
    """The project's modules that ``module`` imports, directly or through others."""
    seen, todo = set(), [module]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        spec = importlib.util.find_spec(name)
        tree = ast.parse(Path(spec.origin).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for found in names:
                if found.split(".")[0] in ("world", "swarm", "metrics") and "." in found:
                    todo.append(found)
    return seen


def test_every_module_behind_the_ideal_engine_is_fingerprinted():
    missing = project_imports("world.engine") - set(ENGINE_MODULES) - NOT_NUMBERS
    assert not missing, f"experiments.provenance.ENGINE_MODULES lacks {sorted(missing)}"
