"""The README and the manual under docs/: short front page, links that resolve, no history talk,
and shell examples whose commands and flags the CLI accepts. Fast: no simulation, no subprocess;
the CLI's parser is built in-process."""
import re
from pathlib import Path

import pytest

from simcar.cli import _build_parser

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"
README_MAX_LINES = 220
HISTORY = re.compile(r"\b(this|previous|next|last|earlier) round\b|first landing|first rounds", re.IGNORECASE)
SHELL_LANGUAGES = {"sh", "bash", "shell", "console", "zsh"}
FENCE = re.compile(r"^\s*(```+|~~~+)\s*([\w+-]*)")
LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
SIMCAR_CALL = re.compile(r"(?:^|[\s/;&|(])simcar\s+(.*)$")


def doc_files() -> list[Path]:
    return [README] + sorted(DOCS.rglob("*.md"))


def blocks(text: str):
    """(language, lines) of each fenced code block, and the prose lines outside them."""
    prose, fenced, lang, current, fence = [], [], None, None, None
    for line in text.splitlines():
        m = FENCE.match(line)
        if current is None and m:
            fence, lang, current = m.group(1), m.group(2).lower(), []
        elif current is not None and line.strip().startswith(fence[:3]) and line.strip().strip(fence[0]) == "":
            fenced.append((lang, current))
            current = None
        elif current is not None:
            current.append(line)
        else:
            prose.append(line)
    return prose, fenced


def links(path: Path) -> list[str]:
    prose, _ = blocks(path.read_text())
    text = re.sub(r"`[^`]*`", "", "\n".join(prose))   # inline code holds no links
    return LINK.findall(text)


def slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    prose, _ = blocks(path.read_text())
    found, seen = set(), {}
    for line in prose:
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m:
            base = slug(m.group(1))
            n = seen.get(base, 0)
            seen[base] = n + 1
            found.add(base if n == 0 else f"{base}-{n}")
    return found


def test_readme_is_a_front_page():
    lines = README.read_text().splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines; at most {README_MAX_LINES}"


def test_the_index_links_every_page():
    index = DOCS / "index.md"
    linked = {(index.parent / target.split("#")[0]).resolve() for target in links(index)
              if not re.match(r"^[a-z]+:", target) and not target.startswith("#")}
    pages = {p.resolve() for p in DOCS.rglob("*.md") if p != index}
    missing = sorted(str(p.relative_to(ROOT)) for p in pages - linked)
    assert not missing, f"docs/index.md does not link {missing}"


@pytest.mark.parametrize("path", doc_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(path):
    broken = []
    for target in links(path):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):   # http:, https:, mailto:
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path.resolve()
        if not dest.exists():
            broken.append(f"{target} (no such file)")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            broken.append(f"{target} (no heading #{anchor})")
    assert not broken, f"{path.relative_to(ROOT)}: broken links {broken}"


@pytest.mark.parametrize("path", doc_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_history_talk(path):
    hits = [f"line {i}: {line.strip()}" for i, line in enumerate(path.read_text().splitlines(), 1)
            if HISTORY.search(line)]
    assert not hits, f"{path.relative_to(ROOT)} speaks of the work's history: {hits}"


def shell_commands(path: Path):
    """(line, the text after `simcar`) of every simcar call in a shell block, continuations joined."""
    _, fenced = blocks(path.read_text())
    for lang, lines in fenced:
        if lang not in SHELL_LANGUAGES:
            continue
        joined, buf = [], ""
        for line in lines:
            if line.rstrip().endswith("\\"):
                buf += line.rstrip()[:-1] + " "
                continue
            joined.append(buf + line)
            buf = ""
        if buf:
            joined.append(buf)
        for line in joined:
            line = line.strip().removeprefix("$ ")
            code = re.split(r"\s#", line, maxsplit=1)[0]
            for segment in re.split(r"\|\||&&|[|;]", code):
                m = SIMCAR_CALL.search(segment)
                if m:
                    yield line, re.split(r"\s[0-9]?>", m.group(1), maxsplit=1)[0]


def test_shell_examples_use_real_commands_and_flags():
    parser = _build_parser()
    commands = parser.commands
    top_flags = set(parser._option_string_actions)
    wrong, seen = [], 0
    for path in doc_files():
        for line, rest in shell_commands(path):
            seen += 1
            words = rest.split()
            if not words:
                continue
            if words[0].startswith("-"):
                bad = [w for w in words if w.startswith("--") and w.split("=")[0] not in top_flags]
                wrong += [f"{path.name}: `{line}`: simcar has no {w}" for w in bad]
                continue
            name = words[0]
            if name not in commands:
                wrong.append(f"{path.name}: `{line}`: no sub-command {name!r}")
                continue
            accepted = set(commands[name]._option_string_actions)
            for w in words[1:]:
                if w.startswith("--") and w.split("=")[0] not in accepted:
                    wrong.append(f"{path.name}: `{line}`: `simcar {name}` has no {w.split('=')[0]}")
    assert seen > 10, "no simcar commands found in the docs' shell blocks"
    assert not wrong, "\n".join(wrong)


def test_the_command_reference_lists_every_flag():
    text = (DOCS / "commands.md").read_text()
    missing = []
    for name, sub in _build_parser().commands.items():
        m = re.search(rf"^### `simcar {re.escape(name)}`\n(.*?)(?=^### |\Z)", text, re.MULTILINE | re.DOTALL)
        if not m:
            missing.append(f"simcar {name} (no section)")
            continue
        for option in sub._option_string_actions:
            if option.startswith("--") and option != "--help" and option not in m.group(1):
                missing.append(f"simcar {name} {option}")
    assert not missing, f"docs/commands.md lacks {missing}; regenerate its command sections"


def test_license_and_citation():
    assert (ROOT / "LICENSE").is_file()
    assert "MIT License" in (ROOT / "LICENSE").read_text()
    cff = ROOT / "CITATION.cff"
    assert cff.is_file()
    try:
        import yaml
    except ImportError:
        pytest.skip("PyYAML is not installed: CITATION.cff exists but is not parsed")
    data = yaml.safe_load(cff.read_text())
    assert str(data["cff-version"]) == "1.2.0"
    assert data["title"] == "simcar" and data["license"] == "MIT" and data["authors"]
    cited = data.get("preferred-citation") or (data.get("references") or [{}])[0]
    assert "Feedforward Compensator" in cited["title"]
