"""Make vendor-style structure FMUs from the library's SDOF FMU (for tests and examples).

A vendor's FMU differs from the library's in what the master must not depend on: dotted
variable names (``frame.F_actuator``, ``shaker.F``, ``sensor.a``), value references that
collide with the other FMUs' (all start at 0), parameters settable only before
initialization (variability "fixed"), another model name and tool - and possibly only a
Model Exchange interface. The binary is the library's: fmpy and the master address
variables by value reference, so renaming them in modelDescription.xml is enough.

Usage: python tests/cosim/data/make_vendor_fmu.py [SRC.fmu] [OUT_DIR]
(default: fmus/sdof.fmu -> tests/cosim/data/vendor_frame.fmu, vendor_frame_me.fmu).
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

RENAME = {
    "x": "sensor.s",
    "v": "sensor.v",
    "a": "sensor.a",
    "der(x)": "der(sensor.s)",
    "der(v)": "der(sensor.v)",
    "F_actuator": "frame.F_actuator",
    "F_disturbance": "shaker.F",
    "m": "frame.m",
    "k": "frame.k",
    "c": "frame.c",
}

#: the port map a user writes for these FMUs (from `vco-cosim inspect` output)
PORTS = {
    "force_input": "frame.F_actuator",
    "disturbance_input": "shaker.F",
    "displacement": "sensor.s",
    "velocity": "sensor.v",
    "acceleration": "sensor.a",
}


def vendor_description(xml: bytes, me_only: bool, interpolate: bool = True) -> bytes:
    """The rewritten modelDescription.xml."""
    root = ET.fromstring(xml)
    root.set("modelName", "Vendor.Frame")
    root.set("generationTool", "VendorSim FMU Export 3.1 (simulated by make_vendor_fmu.py)")
    root.set("description", "Vendor test frame: SDOF with dotted names")
    for var in root.iter("ScalarVariable"):
        name = var.get("name")
        if name in RENAME:
            var.set("name", RENAME[name])
    cs = root.find("CoSimulation")
    if cs is not None:
        if me_only:
            root.remove(cs)
        elif not interpolate:
            cs.set("canInterpolateInputs", "false")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def make_vendor_fmu(src: Path, dst: Path, me_only: bool = False, interpolate: bool = True) -> Path:
    """Copy ``src`` to ``dst`` with a vendor-style modelDescription.xml."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = vendor_description(data, me_only, interpolate)
            zout.writestr(item, data)
    return dst


def main(argv: list[str]) -> int:
    root = Path(__file__).resolve().parents[3]
    src = Path(argv[0]) if argv else root / "fmus" / "sdof.fmu"
    out = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent
    for name, me_only in (("vendor_frame.fmu", False), ("vendor_frame_me.fmu", True)):
        print(make_vendor_fmu(src, out / name, me_only=me_only))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
