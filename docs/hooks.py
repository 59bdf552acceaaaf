"""MkDocs hooks of the documentation site (``mkdocs.yml``: ``hooks``).

- The site mirrors the repository: a page in ``docs/`` sits at its path below ``docs/``, and a
  file elsewhere in the repository that a page links to (REPRODUCTION.md, the report's
  figures, an experiment file) is published at its repository path. Links are written as the
  repository reads them (on GitHub, in an editor) and rewritten here for the site, so one text
  serves both.
- ``<!-- cli-reference -->`` on a page becomes the ``platform`` command's reference, generated
  from its parser (`swarmcomm.cli.reference`).
"""

import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File, Files

REPOSITORY = Path(__file__).resolve().parent.parent
# Repository files published as pages of their own (besides those under docs/).
ROOT_PAGES = ("REPRODUCTION.md",)
LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)(\))")
CLI_REFERENCE = "<!-- cli-reference -->"


def _repository_path(page_uri: str) -> str:
    """Where a site page's source lies in the repository."""
    return page_uri if page_uri in ROOT_PAGES else f"docs/{page_uri}"


def _site_path(repository_path: str) -> str:
    return repository_path.removeprefix("docs/")


def _target(page_uri: str, link: str) -> str | None:
    """The repository path a page's relative link points to; None for URLs and anchors."""
    if re.match(r"^[a-z][a-z0-9+.-]*:", link) or link.startswith(("#", "/")):
        return None
    path = link.split("#", 1)[0]
    if not path:
        return None
    folder = posixpath.dirname(_repository_path(page_uri))
    return posixpath.normpath(posixpath.join(folder, path))


def _sources(files: Files) -> dict[str, str]:
    """Every Markdown page's site path -> its text."""
    return {
        file.src_uri: Path(file.abs_src_path).read_text(encoding="utf-8")
        for file in files.documentation_pages()
        if file.abs_src_path
    }


def on_files(files: Files, config) -> Files:
    for name in ROOT_PAGES:
        files.append(File.generated(config, name, abs_src_path=str(REPOSITORY / name)))
    published = {file.src_uri for file in files}
    for page, text in _sources(files).items():
        for _, link, _ in LINK.findall(text):
            target = _target(page, link)
            if target is None or target.startswith("docs/") or target in published:
                continue
            if (REPOSITORY / target).is_file():
                files.append(File.generated(config, target, abs_src_path=str(REPOSITORY / target)))
                published.add(target)
    return files


def on_page_markdown(markdown: str, page, config, files: Files) -> str:
    page_uri = page.file.src_uri

    def rewrite(match: re.Match) -> str:
        opening, link, closing = match.groups()
        target = _target(page_uri, link)
        if target is None:
            return match.group(0)
        anchor = link[len(link.split("#", 1)[0]) :]
        relative = posixpath.relpath(_site_path(target), posixpath.dirname(page_uri) or ".")
        return f"{opening}{relative}{anchor}{closing}"

    markdown = LINK.sub(rewrite, markdown)
    if CLI_REFERENCE in markdown:
        from swarmcomm.cli.reference import markdown as cli_reference

        markdown = markdown.replace(CLI_REFERENCE, cli_reference())
    return markdown
