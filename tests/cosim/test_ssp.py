"""SSP system structures (.ssd / .ssp) as rigs: same results as the TOML port map."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.runner import run_config
from vco_cosim.cosim.ssp import config_from_ssp, expand_ssp, load_ssp
from vco_cosim.errors import ConfigError

DATA = Path(__file__).resolve().parent / "data" / "ssp"
SSD = DATA / "rco_lqr.ssd"
STRUCTURE_PORTS = {
    "force_input": "F_actuator",
    "disturbance_input": "F_disturbance",
    "displacement": "x",
    "velocity": "v",
    "acceleration": "a",
}
ACTUATOR_PORTS = {
    "command_input": "u",
    "host_displacement": "x_host",
    "host_velocity": "v_host",
    "force_output": "F",
}
RUN = {
    "simulation": {"step": 5e-5, "duration": 0.1, "seed": 3},
    "disturbance": {"kind": "white-noise", "variance": 1.0},
    "controller": {"kind": "lqr", "Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4},
}
SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="1.0" name="rco"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters>
    <ssv:Parameter name="m"><ssv:Real value="1.2"/></ssv:Parameter>
    <ssv:Parameter name="k"><ssv:Real value="1.1e6"/></ssv:Parameter>
    <ssv:Parameter name="c"><ssv:Real value="10.95"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


def port_map_config(fmus: Path, k: float = 1.0e6) -> dict:
    """The TOML port-map rig equivalent to rco_lqr.ssd."""
    return {
        **RUN,
        "structure": {
            "fmu": str(fmus / "sdof.fmu"),
            "ports": STRUCTURE_PORTS,
            "parameters": {"m": 1.2, "k": k, "c": 10.95},
        },
        "actuator": {"fmu": str(fmus / "actuator.fmu"), "ports": ACTUATOR_PORTS},
    }


def simulate(doc: dict) -> np.ndarray:
    result = run_config(RigConfig.from_dict(doc, source="test"))
    assert result.stable
    return result.data.to_numpy()


def same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


def ssd_text() -> str:
    return SSD.read_text()


def write_ssd(folder: Path, text: str, name: str = "rig.ssd") -> Path:
    """An SSD beside the library FMUs' relative path of the shipped example."""
    path = folder / name
    path.write_text(text.replace("../../../../fmus/", f"{SSD.parents[4] / 'fmus'}/"))
    return path


def test_ssd_gives_the_library_port_maps_and_parameters(fmus):
    tables = load_ssp(SSD)
    assert set(tables) == {"structure", "actuator"}
    s, a = tables["structure"], tables["actuator"]
    assert Path(s["fmu"]) == (fmus / "sdof.fmu").resolve()
    assert Path(a["fmu"]) == (fmus / "actuator.fmu").resolve()
    assert s["ports"] == STRUCTURE_PORTS and a["ports"] == ACTUATOR_PORTS
    assert s["parameters"] == {"m": 1.2, "k": 1.0e6, "c": 10.95}
    assert a["parameters"] == {}


def test_ssd_rig_equals_the_port_map_rig_and_the_preset_rig(fmus):
    from_ssd = simulate(config_from_ssp(SSD, RUN))
    assert same(from_ssd, simulate(port_map_config(fmus)))
    preset = {**RUN, "structure": {"preset": "rco"}, "actuator": {"preset": "proof-mass"}}
    assert same(from_ssd, simulate(preset))


def build_ssp(path: Path, fmus: Path, text: str | None = None, ssv: str = SSV) -> Path:
    """An .ssp zip: SystemStructure.ssd + resources/*.fmu + a system-level .ssv binding."""
    if text is None:
        text = ssd_text().replace("../../../../fmus/", "resources/")
        start = text.index("        <ssd:ParameterBindings>")
        end = text.index("</ssd:ParameterBindings>") + len("</ssd:ParameterBindings>\n")
        text = text[:start] + text[end:]
        text = text.replace(
            "    <ssd:Elements>",
            "    <ssd:ParameterBindings>\n      <ssd:ParameterBinding "
            'source="resources/rco.ssv" prefix="structure."/>\n    </ssd:ParameterBindings>\n'
            "    <ssd:Elements>",
            1,
        )
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", text)
        zf.write(fmus / "sdof.fmu", "resources/sdof.fmu")
        zf.write(fmus / "actuator.fmu", "resources/actuator.fmu")
        zf.writestr("resources/rco.ssv", ssv)
    return path


def test_ssp_zip_with_ssv_parameters_equals_the_port_map_rig(fmus, tmp_path, monkeypatch):
    monkeypatch.setenv("VCO_COSIM_SSP_CACHE", str(tmp_path / "cache"))
    ssp = build_ssp(tmp_path / "rig.ssp", fmus)
    tables = load_ssp(ssp)
    assert tables["structure"]["parameters"] == {"m": 1.2, "k": 1.1e6, "c": 10.95}
    assert Path(tables["structure"]["fmu"]).is_relative_to(tmp_path / "cache")
    assert Path(tables["structure"]["fmu"]).read_bytes() == (fmus / "sdof.fmu").read_bytes()
    from_ssp = simulate(config_from_ssp(ssp, RUN))
    assert same(from_ssp, simulate(port_map_config(fmus, k=1.1e6)))
    assert not same(from_ssp, simulate(port_map_config(fmus, k=1.0e6)))
    assert load_ssp(ssp) == tables  # the extracted FMUs are reused


def test_motion_roles_from_system_outputs_without_units(tmp_path):
    text = ssd_text()
    for unit in ("m", "m/s"):
        text = text.replace(f'<ssc:Real unit="{unit}"/>', "")
    text = text.replace(
        '<ssd:Connector name="a" kind="output"><ssc:Real unit="m/s2"/></ssd:Connector>\n'
        "    </ssd:Connectors>",
        '<ssd:Connector name="a" kind="output"><ssc:Real unit="m/s2"/></ssd:Connector>\n'
        '      <ssd:Connector name="v" kind="output"/>\n    </ssd:Connectors>',
        1,
    )
    text = text.replace(
        "    </ssd:Connections>",
        '      <ssd:Connection startElement="structure" startConnector="v" endConnector="v"/>\n'
        "    </ssd:Connections>",
    )
    tables = load_ssp(write_ssd(tmp_path, text))
    assert tables["structure"]["ports"] == STRUCTURE_PORTS
    assert tables["actuator"]["ports"] == ACTUATOR_PORTS


def test_connection_written_backwards_is_oriented_by_kinds(tmp_path):
    text = ssd_text().replace(
        '<ssd:Connection startElement="actuator" startConnector="F"\n'
        '          endElement="structure" endConnector="F_actuator"/>',
        '<ssd:Connection startElement="structure" startConnector="F_actuator"\n'
        '          endElement="actuator" endConnector="F"/>',
    )
    assert load_ssp(write_ssd(tmp_path, text)) == load_ssp(SSD)


def rig_ssd() -> str:
    ns = (
        'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"'
    )
    conns = "".join(
        f'<ssd:Connector name="{n}" kind="{k}"/>'
        for n, k in (
            ("u", "input"),
            ("F_disturbance", "input"),
            ("x", "output"),
            ("v", "output"),
            ("a", "output"),
        )
    )
    links = (
        '<ssd:Connection startConnector="u" endElement="rig" endConnector="u"/>'
        '<ssd:Connection startConnector="F_disturbance" endElement="rig" '
        'endConnector="F_disturbance"/>'
        + "".join(
            f'<ssd:Connection startElement="rig" startConnector="{n}" endConnector="{n}"/>'
            for n in "xva"
        )
    )
    return (
        f'<?xml version="1.0"?><ssd:SystemStructureDescription version="1.0" name="r" {ns}>'
        f'<ssd:System name="s"><ssd:Connectors>{conns}</ssd:Connectors><ssd:Elements>'
        '<ssd:Component name="rig" source="../../../../fmus/rig_sdof.fmu">'
        f"<ssd:Connectors>{conns}</ssd:Connectors></ssd:Component></ssd:Elements>"
        f"<ssd:Connections>{links}</ssd:Connections></ssd:System>"
        "</ssd:SystemStructureDescription>"
    )


def test_single_rig_fmu_system_equals_the_rig_preset(fmus, tmp_path):
    path = write_ssd(tmp_path, rig_ssd())
    tables = load_ssp(path)
    assert set(tables) == {"rig"}
    assert tables["rig"]["ports"] == {
        "command_input": "u",
        "disturbance_input": "F_disturbance",
        "acceleration": "a",
        "displacement": "x",
        "velocity": "v",
    }
    assert same(
        simulate(config_from_ssp(path, RUN)), simulate({**RUN, "rig": {"preset": "rig_sdof"}})
    )


def test_config_from_ssp_keeps_base_keys_and_base_parameters_win():
    doc = config_from_ssp(
        SSD,
        {
            **RUN,
            "structure": {"parameters": {"k": 2e6}, "rtol": 1e-8},
            "actuator": {"stiffness_error": 0.1},
        },
    )
    assert doc["structure"]["parameters"] == {"m": 1.2, "k": 2e6, "c": 10.95}
    assert doc["structure"]["rtol"] == 1e-8 and doc["actuator"]["stiffness_error"] == 0.1
    assert doc["controller"] == RUN["controller"]
    cfg = RigConfig.from_dict(doc, source="t")
    assert cfg.structure.parameters["k"] == 2e6


def test_expand_ssp_resolves_a_top_level_key_relative_to_the_config():
    doc = expand_ssp({"ssp": "rco_lqr.ssd", **RUN}, DATA)
    assert "ssp" not in doc and doc["structure"]["ports"] == STRUCTURE_PORTS
    assert expand_ssp(dict(RUN), DATA) == RUN


@pytest.mark.parametrize(
    "section, key", [("structure", "preset"), ("actuator", "fmu"), ("structure", "ports")]
)
def test_config_from_ssp_rejects_what_the_ssp_defines(section, key):
    with pytest.raises(ConfigError, match=rf"\[{section}\] {key}: the SSP rco_lqr.ssd"):
        config_from_ssp(SSD, {section: {key: "x"}})


def test_config_from_ssp_rejects_a_rig_table_for_a_coupled_system():
    with pytest.raises(ConfigError, match="remove \\[rig\\]"):
        config_from_ssp(SSD, {"rig": {"preset": "rig_sdof"}})


BAD = [
    (
        '<ssd:Connector name="F_disturbance" kind="input"><ssc:Real unit="N"/></ssd:Connector>\n'
        '      <ssd:Connector name="u"',
        '<ssd:Connector name="disturbance" kind="input"/>\n      <ssd:Connector name="u"',
        "connector 'F_disturbance' is not declared on the system",
    ),
    ("../../../../fmus/actuator.fmu", "missing.fmu", "source 'missing.fmu': no such file"),
    (
        '<ssd:Connection startConnector="u" endElement="actuator" endConnector="u"/>',
        "",
        "system connector 'u' is not connected",
    ),
    (
        'endElement="actuator" endConnector="x_host"/>',
        'endElement="actuator" endConnector="x_host">'
        '<ssc:LinearTransformation factor="2"/></ssd:Connection>',
        "linear transformations are not supported",
    ),
    ('<ssv:Real value="1.2"/>', '<ssv:Integer value="1"/>', "only Real values"),
    (
        'endConnector="v_host"/>',
        'endConnector="v_hose"/>',
        "connector 'v_hose' is not declared on component 'actuator'",
    ),
    (
        'kind="output"><ssc:Real unit="m"/>',
        'kind="sideways"><ssc:Real unit="m"/>',
        "does not conform to the SSP schema",
    ),
    (
        '<ssd:Connection startConnector="u" endElement="actuator" endConnector="u"/>',
        '<ssd:Connection startConnector="u" endElement="actuator" endConnector="u"/>'
        '<ssd:Connection startElement="actuator" startConnector="u" '
        'endElement="structure" endConnector="F_disturbance"/>',
        "a connection must run from an output",
    ),
    ("</ssd:System>", "</ssd:Sys>", "not well-formed XML"),
]


@pytest.mark.parametrize("old, new, message", BAD)
def test_bad_ssd_names_file_element_and_line(tmp_path, old, new, message):
    text = ssd_text()
    assert old in text
    path = write_ssd(tmp_path, text.replace(old, new, 1), "bad.ssd")
    with pytest.raises(ConfigError) as info:
        load_ssp(path)
    assert str(info.value).startswith("bad.ssd") and message in str(info.value)


def test_ambiguous_motion_connections_say_how_to_fix(tmp_path):
    text = ssd_text().replace('<ssc:Real unit="m"/>', "").replace('<ssc:Real unit="m/s"/>', "")
    with pytest.raises(
        ConfigError,
        match=r"bad.ssd \(line \d+\): connection structure\.x -> "
        r"actuator\.x_host: cannot tell displacement",
    ):
        load_ssp(write_ssd(tmp_path, text, "bad.ssd"))


def test_three_components_are_rejected(tmp_path):
    text = ssd_text()
    start = text.index('      <ssd:Component name="actuator"')
    end = text.index("</ssd:Component>", start) + len("</ssd:Component>\n")
    extra = text[start:end].replace('name="actuator"', 'name="actuator2"')
    with pytest.raises(ConfigError, match="3 components; expected 2"):
        load_ssp(write_ssd(tmp_path, text[:end] + extra + text[end:], "bad.ssd"))


def test_ssp_without_ssd_and_with_escaping_source(fmus, tmp_path):
    empty = tmp_path / "empty.ssp"
    with zipfile.ZipFile(empty, "w") as zf:
        zf.writestr("resources/x.txt", "x")
    with pytest.raises(ConfigError, match="empty.ssp: no SystemStructure.ssd"):
        load_ssp(empty)
    text = (
        ssd_text()
        .replace("../../../../fmus/sdof.fmu", "../sdof.fmu")
        .replace("../../../../fmus/", "resources/")
    )
    ssp = build_ssp(tmp_path / "esc.ssp", fmus, text=text)
    with pytest.raises(ConfigError, match="must stay inside the archive"):
        load_ssp(ssp)


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="no such SSP/SSD file"):
        load_ssp(tmp_path / "nope.ssd")


def test_load_config_takes_an_ssd_a_toml_with_ssp_key_and_a_plain_toml(tmp_path, fmus):
    from vco_cosim.cosim.config import load_config as load_config_with_ssp

    cfg = load_config_with_ssp(SSD)
    assert cfg.structure.fmu == (fmus / "sdof.fmu").resolve()
    assert cfg.structure.ports == STRUCTURE_PORTS and cfg.actuator.ports == ACTUATOR_PORTS
    toml = tmp_path / "rig.toml"
    toml.write_text(
        f'ssp = "{SSD}"\n[simulation]\nduration = 0.1\n'
        '[controller]\nkind = "lqr"\n[structure.parameters]\nk = 2e6\n'
    )
    cfg = load_config_with_ssp(toml)
    assert cfg.duration == 0.1 and cfg.controller["kind"] == "lqr"
    assert cfg.structure.parameters == {"m": 1.2, "k": 2e6, "c": 10.95}
    plain = tmp_path / "plain.toml"
    plain.write_text('[structure]\npreset = "rco"\n')
    assert load_config_with_ssp(plain).structure.preset == "rco"
