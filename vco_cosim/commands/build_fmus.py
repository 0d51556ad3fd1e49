"""`vco-cosim build-fmus`: build the library FMUs from Modelica, or check they are current."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vco_cosim.commands._common import add_overwrite_arguments, overwrite_allowed
from vco_cosim.paths import fmus_dir, is_installed_copy, modelica_dir

NAME = "build-fmus"
HELP = (
    "Build the FMUs listed in modelica/build.toml (pymoca -> CasADi C -> FMI 2.0 ME+CS), "
    "or --check that the checked-in FMUs match their Modelica sources."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--manifest",
        default=None,
        metavar="TOML",
        help="build manifest (default: modelica/build.toml)",
    )
    parser.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="output folder (default: the checkout's fmus/; required for an installed package)",
    )
    parser.add_argument(
        "--only", nargs="+", default=None, metavar="NAME", help="build only these FMUs"
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="build nothing; exit 1 listing every FMU that is missing or stale",
    )
    parser.add_argument(
        "--stepping",
        choices=("exact", "rk4"),
        default=None,
        help="CS doStep integrator for every FMU, overriding build.toml: rk4 substeps, or "
        "the exact discretisation wherever the model is linear time-invariant",
    )
    parser.add_argument(
        "--fmi",
        type=int,
        choices=(2, 3),
        default=2,
        help="FMI version of the FMUs (default 2; 3 needs --out: fmus/ holds the FMI 2 ones)",
    )
    add_overwrite_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from vco_cosim.fmu.build import build_all, check_all

    toml = args.manifest or str(modelica_dir() / "build.toml")
    if args.out is None and not args.check and is_installed_copy():
        from vco_cosim.errors import ConfigError

        raise ConfigError(
            f"vco-cosim is an installed package: its FMUs ({fmus_dir()}) are not rebuilt in "
            "place; give --out DIR"
        )
    if args.fmi == 3 and (args.out is None or Path(args.out).resolve() == fmus_dir().resolve()):
        from vco_cosim.errors import ConfigError

        raise ConfigError(f"build-fmus --fmi 3: give --out DIR (other than {fmus_dir()})")
    out = args.out or str(fmus_dir())
    if args.check:
        problems = check_all(toml, out)
        if args.only:
            problems = [p for p in problems if p.split(":", 1)[0] in args.only]
        if problems:
            for problem in problems:
                print(f"build-fmus --check: {problem}", file=sys.stderr)
            print(f"{len(problems)} problem(s); run `vco-cosim build-fmus`", file=sys.stderr)
            return 1
        print(f"all FMUs in {out} are up to date with {toml}")
        return 0
    from vco_cosim.outputs import prepare_folder_in_place

    # the folder is updated in place, FMU by FMU; its manifest.json marks it as ours
    inputs = [toml, Path(toml).parent]
    prepare_folder_in_place(out, NAME, inputs=inputs, overwrite=overwrite_allowed(args))
    results = build_all(toml, out, only=args.only, stepping=args.stepping, fmi=args.fmi)
    total = sum(r.seconds for r in results)
    print(f"built {len(results)} FMU(s) into {out} in {total:.1f} s")
    return 0
