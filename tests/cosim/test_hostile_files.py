"""Hostile or broken SSP/SSV/FMU files: each is refused with one clear sentence, and nothing is
ever written outside the temporary folder."""

from __future__ import annotations

import shutil
import stat
import zipfile
from pathlib import Path

import pytest

from ehss.cli import main
from ehss.cosim.ssp import SspError, open_ssp
from ehss.cosim.ssp_write import write_ssd
from tests.cosim.conftest import NOMINAL_PLANT, tiny_system

SSD = "SystemStructure.ssd"


def unpacked(tmp_path: Path, tiny_fmus: dict[str, Path], **system_kwargs: object) -> Path:
    """The tiny loop as a folder package."""
    folder = tmp_path / "pkg"
    write_ssd(tiny_system({"nominal": NOMINAL_PLANT}, **system_kwargs), folder)  # type: ignore[arg-type]
    (folder / "resources").mkdir()
    shutil.copyfile(tiny_fmus["plant"], folder / "resources" / "TinyPlant.fmu")
    shutil.copyfile(tiny_fmus["ctrl"], folder / "resources" / "TinyController.fmu")
    return folder


def edit(folder: Path, old: str, new: str, name: str = SSD) -> Path:
    path = folder / name
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))
    return folder


def rejected(path: Path, match: str) -> None:
    with pytest.raises(SspError, match=match), open_ssp(path):
        pass


def zip_with(tmp_path: Path, entries: dict[str, bytes], symlink: str | None = None) -> Path:
    archive = tmp_path / "hostile.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        for name, data in entries.items():
            zf.writestr(name, data)
        if symlink:
            info = zipfile.ZipInfo(symlink)
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
            zf.writestr(info, "/etc/passwd")
    return archive


@pytest.mark.parametrize(
    ("entry", "match"),
    [
        ("../escaped.txt", "points outside its folder"),
        ("resources/../../escaped.txt", "points outside its folder"),
        ("/tmp/ehss_escaped_absolute.txt", "is an absolute path"),
    ],
)
def test_zip_entries_that_leave_the_folder_are_refused(
    tmp_path: Path, entry: str, match: str
) -> None:
    inner = tmp_path / "inner"
    inner.mkdir()
    archive = zip_with(inner, {SSD: b"<x/>", entry: b"owned"})
    rejected(archive, match)
    assert not (tmp_path / "escaped.txt").exists()
    assert not (inner / "escaped.txt").exists()
    assert not Path("/tmp/ehss_escaped_absolute.txt").exists()


def test_a_symbolic_link_in_the_zip_is_refused(tmp_path: Path) -> None:
    rejected(zip_with(tmp_path, {SSD: b"<x/>"}, symlink="resources/link"), "symbolic link")


BILLION_LAUGHS = b"""<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
<!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">]>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
 name="&lol3;" version="1.0"/>"""

EXTERNAL_ENTITY = b"""<?xml version="1.0"?>
<!DOCTYPE x [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
 name="&xxe;" version="1.0"/>"""


@pytest.mark.parametrize("xml", [BILLION_LAUGHS, EXTERNAL_ENTITY], ids=["laughs", "external"])
def test_xml_with_entity_declarations_is_refused(tmp_path: Path, xml: bytes) -> None:
    rejected(zip_with(tmp_path, {SSD: xml}), "refused: the XML declares a DTD or entities")
    (tmp_path / SSD).write_bytes(xml)
    rejected(tmp_path, "refused: the XML declares a DTD or entities")


def test_an_ssv_with_entities_is_refused(tmp_path: Path, tiny_fmus: dict[str, Path]) -> None:
    folder = unpacked(tmp_path, tiny_fmus)
    ssv = folder / "parameters" / "plant_nominal.ssv"
    ssv.write_bytes(EXTERNAL_ENTITY)
    rejected(folder, "plant_nominal.ssv: refused: the XML declares a DTD or entities")


def test_an_fmu_whose_model_description_declares_entities_is_refused(
    tmp_path: Path, tiny_fmus: dict[str, Path]
) -> None:
    folder = unpacked(tmp_path, tiny_fmus)
    fmu = folder / "resources" / "TinyPlant.fmu"
    with zipfile.ZipFile(tiny_fmus["plant"]) as src, zipfile.ZipFile(fmu, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b"?>", b'?>\n<!DOCTYPE x [<!ENTITY e "e">]>', 1)
            dst.writestr(item, data)
    rejected(folder, "component 'plant'.*refused: the XML declares a DTD or entities")


def test_a_missing_fmu_is_named(tmp_path: Path, tiny_fmus: dict[str, Path]) -> None:
    folder = unpacked(tmp_path, tiny_fmus)
    (folder / "resources" / "TinyPlant.fmu").unlink()
    rejected(folder, "component 'plant': FMU 'resources/TinyPlant.fmu' not found")


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        (
            '<ssd:Connector name="y" kind="output">',
            '<ssd:Connector name="y_out" kind="output">',
            "connection plant.y -> ctrl.y: component 'plant' has no connector 'y'",
        ),
        (
            '<ssd:Connector name="e1" kind="output">',
            '<ssd:Connector name="e2" kind="output">',
            "component 'ctrl': connector 'e2' is not a variable of TinyController.fmu",
        ),
        (
            '<ssd:Connector name="e1" kind="output"><ssc:Real/>',
            '<ssd:Connector name="e1" kind="output"><ssc:Integer/>',
            "connector 'e1' is declared Integer but is Real in TinyController.fmu",
        ),
        (
            '<ssd:Connector name="u" kind="input"><ssc:Real/>',
            '<ssd:Connector name="u" kind="input"><ssc:Integer/>',
            "connection ctrl.u -> plant.u joins mismatched types Real and Integer",
        ),
        (
            'startElement="ctrl" startConnector="u"',
            'startElement="ctrl" startConnector="e1"',
            "connection ctrl.e1 -> plant.u joins mismatched units 'rad' and 'V'",
        ),
        (
            '<ssd:Connector name="u" kind="input"><ssc:Real/>',
            '<ssd:Connector name="u" kind="input"><ssc:Real unit="A"/>',
            "component 'plant': connector 'u' is declared in 'A' but TinyPlant.fmu has it in 'V'",
        ),
        (
            '<ssd:Connector name="u" kind="input">',
            '<ssd:Connector name="u" kind="output">',
            "ends at output 'u', not at an input",
        ),
        ("<ssc:Real/></ssd:Connector>", "</ssd:Connector>", "needs exactly one type child"),
        (
            'source="resources/TinyPlant.fmu"',
            'source="../TinyPlant.fmu"',
            "points outside its folder",
        ),
        (
            'source="parameters/plant_nominal.ssv"',
            'source="/etc/passwd"',
            "is an absolute path",
        ),
        (
            'source="parameters/plant_nominal.ssv"',
            'source="http://example.com/p.ssv"',
            "is not a path inside the package",
        ),
        ('baseStepSize="0.001"', 'baseStepSize="-1"', "baseStepSize must be a positive"),
        ('stopTime="0.2"', 'stopTime="soon"', "stopTime = 'soon' is not a number"),
    ],
)
def test_a_broken_ssd_is_refused_with_a_sentence_naming_the_problem(
    tmp_path: Path, tiny_fmus: dict[str, Path], old: str, new: str, match: str
) -> None:
    rejected(edit(unpacked(tmp_path, tiny_fmus), old, new), match)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        (
            '<ssv:Parameter name="k">',
            '<ssv:Parameter name="kk">',
            "parameter set 'nominal' sets 'kk', which is not a variable of TinyPlant.fmu",
        ),
        (
            '<ssv:Parameter name="k">',
            '<ssv:Parameter name="y">',
            "sets 'y', a continuous output of TinyPlant.fmu that cannot be set",
        ),
        ('<ssv:Real value="5.0"/>', '<ssv:Integer value="5"/>', "gives 'k' a Integer value"),
        ('<ssv:Real value="5.0"/>', '<ssv:Real value="five"/>', "k = 'five' is not a number"),
        ('<ssv:Real value="5.0"/>', '<ssv:Real value="5.0" unit="m"/>', "gives 'k' in 'm'"),
    ],
)
def test_a_parameter_set_for_a_variable_that_cannot_take_it_is_refused(
    tmp_path: Path, tiny_fmus: dict[str, Path], old: str, new: str, match: str
) -> None:
    folder = unpacked(tmp_path, tiny_fmus)
    rejected(edit(folder, old, new, "parameters/plant_nominal.ssv"), match)


def test_the_cli_refuses_a_hostile_package_with_one_line_and_no_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    archive = zip_with(tmp_path, {SSD: b"<x/>", "../escaped.txt": b"owned"})
    out = tmp_path / "out"
    assert main(["simulate", str(archive), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ehss simulate: hostile.ssp: refused")
    assert not out.exists() and not (tmp_path.parent / "escaped.txt").exists()
