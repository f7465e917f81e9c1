"""The import contract between the parts (docs/architecture.md), read from the source with ast.

Each rule names a part and the parts it must not import, at module level or
inside a function. A rule that breaks lists every offending import.
"""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "pipeline"

# The numerics: arrays and plain values in and out, no files, no command line.
NUMERICS = ("pipeline.model", "pipeline.kinematics", "pipeline.sensors", "pipeline.compare",
            "pipeline.uncertainty", "pipeline.cfc", "pipeline.onset", "pipeline.calibration")
# Parts that read or write files (the run configuration included).
FILE_IO = ("pipeline.ioutil", "pipeline.tables", "pipeline.config", "pipeline.adapter",
           "pipeline.stages", "pipeline.commands", "pipeline.cli", "pipeline.studies",
           "pipeline.studies_report", "pipeline.report", "pipeline.vision", "pipeline.synth")


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports(path: Path) -> list[tuple[str, str | None, int]]:
    """(imported module, imported name or None, line) of every import in a file."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    try:
        me = module_name(path)
    except ValueError:  # a file outside the package: no relative imports to resolve
        me = ""
    pkg = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = []
    for node in sorted(ast.walk(tree), key=lambda n: getattr(n, "lineno", 0)):
        if isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            for a in node.names:
                # "from pipeline import stages" imports the module pipeline.stages
                out.append((f"{base}.{a.name}" if base == "pipeline" else base, a.name,
                            node.lineno))
    return out


def inside(name: str, parts) -> bool:
    return any(name == p or name.startswith(p + ".") for p in parts)


def sources(part: str) -> list[Path]:
    p = PKG.parent / Path(*part.split("."))
    return sorted(p.rglob("*.py")) if p.is_dir() else [p.with_suffix(".py")]


def offending(parts, forbidden) -> list[str]:
    bad = []
    for part in parts:
        for f in sources(part):
            for mod, name, line in imports(f):
                if inside(mod, forbidden) and not inside(mod, [part]):
                    bad.append(f"{f.relative_to(PKG.parent)}:{line} imports {mod}"
                               + (f".{name}" if name and not mod.endswith(name) else ""))
    return bad


RULES = {
    "model": (["pipeline.model"],
              ["pipeline.config", "pipeline.vision", "pipeline.report", "pipeline.stages",
               "pipeline.commands", "pipeline.cli", "pipeline.adapter", "pipeline.studies",
               "pipeline.ioutil", "pipeline.tables"]),
    "vision without report": (["pipeline.vision"], ["pipeline.report"]),
    "report without vision": (["pipeline.report"], ["pipeline.vision"]),
    "numerics without file I/O": (list(NUMERICS), list(FILE_IO)),
    "library below the commands": (
        ["pipeline.model", "pipeline.kinematics", "pipeline.sensors", "pipeline.compare",
         "pipeline.uncertainty", "pipeline.calibration", "pipeline.config", "pipeline.adapter", "pipeline.tables",
         "pipeline.ioutil", "pipeline.stages", "pipeline.studies", "pipeline.studies_report",
         "pipeline.report", "pipeline.vision", "pipeline.synth"],
        ["pipeline.commands", "pipeline.cli"]),
    "adapter and studies below the stages": (["pipeline.adapter", "pipeline.studies"],
                                             ["pipeline.stages"]),
}


@pytest.mark.parametrize("rule", list(RULES))
def test_import_contract(rule):
    parts, forbidden = RULES[rule]
    assert offending(parts, forbidden) == []


# OpenCV is vision's; the synthetic runs render their videos and chessboards with it too.
CV2_OWNERS = ("pipeline.vision", "pipeline.synth")


def test_only_vision_and_synth_import_cv2():
    others = sorted({module_name(f).split(".")[1] for f in PKG.rglob("*.py")
                     if not inside(module_name(f), CV2_OWNERS) and module_name(f) != "pipeline"})
    assert "stages" in others and "report" in others
    assert offending([f"pipeline.{p}" for p in others], ["cv2"]) == []
    # the rule sees the imports it forbids: the owners do import cv2
    assert offending(list(CV2_OWNERS), ["cv2"])


def test_the_checker_sees_imports_inside_functions(tmp_path):
    # the oracle for the checker itself: late and package-level imports are all found
    f = tmp_path / "probe.py"
    f.write_text("import numpy\nfrom pipeline import stages\n\n\ndef f():\n"
                 "    from pipeline.stages.runner import Stage\n", encoding="utf-8")
    found = [(m, line) for m, _, line in imports(f)]
    assert found == [("numpy", 1), ("pipeline.stages", 2), ("pipeline.stages.runner", 6)]
    assert inside("pipeline.stages.runner", ["pipeline.stages"])
    assert not inside("pipeline.stages_old", ["pipeline.stages"])
    # and a real import of the tree is reported with its place
    assert any(b.startswith("pipeline/vision/track.py:") and "pipeline.errors" in b
               for b in offending(["pipeline.vision"], ["pipeline.errors"]))


def test_every_part_named_exists():
    for part in set(NUMERICS + FILE_IO):
        assert sources(part) and all(p.is_file() for p in sources(part)), part


# Library parts whose messages must not speak the command line's language.
NO_FLAGS = ("pipeline.stages", "pipeline.studies", "pipeline.adapter", "pipeline.tables",
            "pipeline.config", "pipeline.compare", "pipeline.uncertainty",
            "pipeline.studies_report")


def flag_words(path: Path) -> list[str]:
    """String literals (f-strings included) that name a command-line option such as --alpha."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))
            and n.body and isinstance(n.body[0], ast.Expr)
            and isinstance(n.body[0].value, ast.Constant)}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            for word in node.value.split():
                w = word.strip("`'\"(),;:.")
                if w.startswith("--") and len(w) > 2 and w[2].isalpha():
                    out.append(f"{path.name}:{node.lineno} {w}")
    return out


def test_library_messages_name_no_flags():
    assert [w for part in NO_FLAGS for f in sources(part) for w in flag_words(f)] == []


def test_flag_words_finds_an_option_in_a_message(tmp_path):
    f = tmp_path / "m.py"
    f.write_text('"""Docs may say --alpha."""\nx = 1\nraise ValueError(f"--t-end: must be > 0, '
                 'got {x}")\n', encoding="utf-8")
    assert [w.split()[-1] for w in flag_words(f)] == ["--t-end"]
