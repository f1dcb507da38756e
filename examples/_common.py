"""Shared command-line options of the examples: where the FMUs are, where output goes."""
from __future__ import annotations

import argparse
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent   # the repository, or a `cruisefmu init` project


def options(description: str) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--fmus", type=Path, default=None,
                   help="folder of the built FMUs (default: the project's fmus/ where they are "
                        "built, else the per-user cache, built on first use)")
    p.add_argument("--out", type=Path, default=ROOT / "out" / "examples",
                   help="folder for the figures (default: out/examples)")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    return args
