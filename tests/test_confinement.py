"""Confinement of MJCF: includes and asset files outside the allowed folders are refused before
MuJoCo reads them; inside ones pass and the model still loads."""

from __future__ import annotations

from pathlib import Path

import mujoco
import pytest

from glovesim.errors import ScenarioError
from glovesim.paths import MJCF_DIR, SCENARIOS_DIR
from glovesim.sim.confinement import MAX_INCLUDES, allowed_roots, check_mjcf, confine

BODY = '<worldbody><body name="object"><geom size="0.02"/></body></worldbody>'


def _layout(tmp_path: Path) -> tuple[Path, Path]:
    """tmp/mine (the scenario's folder) and tmp/elsewhere (outside it)."""
    mine, elsewhere = tmp_path / "mine", tmp_path / "elsewhere"
    mine.mkdir()
    elsewhere.mkdir()
    return mine, elsewhere


def _check(model: Path, folder: Path, **kwargs: bool) -> None:
    check_mjcf(model, allowed_roots(folder), "s.toml", "[object].name", **kwargs)


def test_roots_are_the_folder_and_the_packaged_assets(tmp_path: Path) -> None:
    assert allowed_roots(tmp_path) == (
        tmp_path.resolve(),
        MJCF_DIR.resolve(),
        SCENARIOS_DIR.resolve(),
    )


def test_confine_resolves_dots_and_symlinks(tmp_path: Path) -> None:
    mine, elsewhere = _layout(tmp_path)
    roots = allowed_roots(mine)
    assert confine(mine / "a" / "b.csv", roots, "s.toml", "[source].file") == mine / "a" / "b.csv"
    assert confine(MJCF_DIR / "objects" / "can.xml", roots, "s.toml", "[object].name")
    with pytest.raises(ScenarioError, match=r"s\.toml: \[source\]\.file: .*outside.*allow-outs"):
        confine(mine / ".." / "elsewhere" / "x.csv", roots, "s.toml", "[source].file")
    (mine / "link.csv").symlink_to(elsewhere / "x.csv")
    with pytest.raises(ScenarioError, match="outside"):
        confine(mine / "link.csv", roots, "s.toml", "[source].file")
    assert confine(mine / "link.csv", roots, "s.toml", "[source].file", allow_outside=True)


def test_an_include_inside_passes_and_loads(tmp_path: Path) -> None:
    mine, _ = _layout(tmp_path)
    (mine / "parts").mkdir()
    (mine / "parts" / "body.xml").write_text(f"<mujoco>{BODY}</mujoco>")
    model = mine / "obj.xml"
    model.write_text('<mujoco><include file="parts/body.xml"/></mujoco>')
    _check(model, mine)
    assert mujoco.MjSpec.from_file(str(model)).body("object") is not None


@pytest.mark.parametrize(
    "xml",
    [
        '<mujoco><include file="../elsewhere/body.xml"/></mujoco>',
        '<mujoco><include file="/etc/hostname"/>' + BODY + "</mujoco>",
        '<mujoco><compiler meshdir="../elsewhere"/>' + BODY + "</mujoco>",
        '<mujoco><compiler texturedir="/"/>' + BODY + "</mujoco>",
        '<mujoco><asset><mesh name="m" file="../elsewhere/m.stl"/></asset>' + BODY + "</mujoco>",
        '<mujoco><asset><texture name="t" type="cube" fileright="/etc/t.png"/></asset>'
        + BODY
        + "</mujoco>",
        '<mujoco><asset><hfield name="h" file="../../x.png"/></asset>' + BODY + "</mujoco>",
    ],
    ids=["include", "absolute-include", "meshdir", "texturedir", "mesh", "cube-face", "hfield"],
)
def test_anything_outside_is_refused_naming_file_and_field(tmp_path: Path, xml: str) -> None:
    mine, elsewhere = _layout(tmp_path)
    (elsewhere / "body.xml").write_text(f"<mujoco>{BODY}</mujoco>")
    model = mine / "obj.xml"
    model.write_text(xml)
    with pytest.raises(ScenarioError, match=r"^s\.toml: \[object\]\.name: obj\.xml <.*outside"):
        _check(model, mine)
    _check(model, mine, allow_outside=True)  # trusted: MuJoCo decides


def test_a_nested_include_and_a_symlinked_one_are_followed(tmp_path: Path) -> None:
    mine, elsewhere = _layout(tmp_path)
    (elsewhere / "secret.xml").write_text(f"<mujoco>{BODY}</mujoco>")
    (mine / "inner.xml").write_text('<mujoco><include file="../elsewhere/secret.xml"/></mujoco>')
    model = mine / "obj.xml"
    model.write_text('<mujoco><include file="inner.xml"/></mujoco>')
    with pytest.raises(ScenarioError, match=r"inner\.xml <include file>.*outside"):
        _check(model, mine)
    (mine / "inner.xml").unlink()
    (mine / "inner.xml").symlink_to(elsewhere / "secret.xml")
    with pytest.raises(ScenarioError, match="outside"):
        _check(model, mine)


def test_include_loops_and_floods_are_bounded(tmp_path: Path) -> None:
    mine, _ = _layout(tmp_path)
    loop = mine / "loop.xml"
    loop.write_text(f'<mujoco><include file="loop.xml"/>{BODY}</mujoco>')
    _check(loop, mine)  # each file read once; MuJoCo itself reports the repeated include
    includes = "".join(f'<include file="p{k}.xml"/>' for k in range(MAX_INCLUDES + 1))
    for k in range(MAX_INCLUDES + 1):
        (mine / f"p{k}.xml").write_text("<mujoco/>")
    flood = mine / "flood.xml"
    flood.write_text(f"<mujoco>{includes}</mujoco>")
    with pytest.raises(ScenarioError, match=f"more than {MAX_INCLUDES} files"):
        _check(flood, mine)


def test_malformed_xml_names_the_file(tmp_path: Path) -> None:
    mine, _ = _layout(tmp_path)
    model = mine / "obj.xml"
    model.write_text("<mujoco><worldbody>")
    with pytest.raises(ScenarioError, match=r"s\.toml: \[object\]\.name: .*obj\.xml: not valid"):
        _check(model, mine)
