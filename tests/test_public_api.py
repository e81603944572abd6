import importlib
from pathlib import Path

import pytest

import api_page  # tests/api_page.py

SRC = Path(__file__).resolve().parents[1] / "src" / "forcesense"


def _all_modules() -> list[str]:
    names = []
    for path in sorted(SRC.rglob("*.py")):
        parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        if parts[-1] == "__main__":
            continue
        names.append(".".join(parts))
    return names


MODULES = _all_modules()
FACES = [face for face, _ in api_page.FACES]


@pytest.mark.parametrize("name", MODULES)
def test_every_name_in_all_exists(name):
    module = importlib.import_module(name)
    public = getattr(module, "__all__", None)
    if public is None:
        # the command line and its demos are applications: register()/main(), no API
        entry_point = name.split(".")[1:2] in (["cli"], ["demo"])
        assert entry_point or name.rsplit(".", 1)[-1].startswith("_"), (
            f"{name} has no __all__: list its public names"
        )
        return
    assert public or name in FACES, f"{name} has an empty __all__"
    for attr in public:
        assert hasattr(module, attr), f"{name}.__all__ lists {attr!r}, which does not exist"


def test_every_error_is_a_forcesense_error():
    from forcesense import errors

    for attr in errors.__all__:
        assert issubclass(getattr(errors, attr), errors.ForcesenseError)


def test_py_typed_is_shipped():
    from importlib.resources import files

    assert files("forcesense").joinpath("py.typed").is_file()


@pytest.mark.parametrize("face", FACES)
def test_faces_export_what_users_need(face):
    module = importlib.import_module(face)
    assert module.__all__, f"{face} is a package face with nothing in __all__"


def test_the_api_page_is_current():
    assert api_page.PAGE.read_text(encoding="utf-8") == api_page.render(), (
        "docs/api.md is out of date: run python tests/api_page.py"
    )
