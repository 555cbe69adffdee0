"""MkDocs hook: the committed figures under results/ become part of the site, so the pages show them without
copies in docs/."""

from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parent.parent
FIGURE_SUFFIXES = (".png", ".gif", ".svg")


def on_files(files, config):
    for path in sorted((ROOT / "results").rglob("*")):
        if path.suffix in FIGURE_SUFFIXES and path.is_file():
            files.append(File(str(path.relative_to(ROOT)), src_dir=str(ROOT), dest_dir=config["site_dir"],
                              use_directory_urls=config["use_directory_urls"]))
    return files
