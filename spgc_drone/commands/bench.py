"""``spgc bench``: every benchmark module in spgc_drone.bench, one table, ratios against same-run baselines."""

from __future__ import annotations

import importlib
import pkgutil
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser("bench", help="measure speed on this machine and print one table")
    p.add_argument("--quick", action="store_true", help="shorter runs (noisier figures)")
    p.add_argument("areas", nargs="*", help="only these areas (module names in spgc_drone.bench)")
    p.set_defaults(func=bench)


def bench(args) -> int:
    """Run the chosen areas in name order, printing each area's rows as soon as it ends: a run stopped with
    Ctrl-C keeps the rows of every area that finished."""
    from spgc_drone import bench as package

    names = sorted(m.name for m in pkgutil.iter_modules(package.__path__))
    unknown = [a for a in args.areas if a not in names]
    if unknown:
        print(f"spgc bench: expected areas among {', '.join(names)}, found {', '.join(unknown)}", file=sys.stderr)
        return 2
    name = ""
    try:
        print(table_header(), flush=True)
        for name in names:
            if args.areas and name not in args.areas:
                continue
            print(f"running {name} ...", file=sys.stderr, flush=True)
            rows = _area_rows(package.__name__, name, args.quick)
            for r in rows:
                print(format_row(r), flush=True)
    except KeyboardInterrupt:  # wherever it lands, even in a print: the rows printed so far stand
        print(f"spgc bench: interrupted in {name or 'the header'}; the rows above are the areas that finished",
              file=sys.stderr)
        return 130
    return 0


def _area_rows(package: str, name: str, quick: bool) -> list[dict]:
    module = importlib.import_module(f"{package}.{name}")
    try:
        return module.run(quick=quick)
    except Exception as exc:  # a broken benchmark must not hide the others' figures
        return [{"area": name, "name": "FAILED", "value": float("nan"), "unit": "", "note": repr(exc)}]


def table_header() -> str:
    """The table's column names and rule."""
    header = f"{'area':<10} {'benchmark':<44} {'value':>12} {'unit':<10} {'baseline':>12} {'ratio':>8}  note"
    return f"{header}\n{'-' * len(header)}"


def format_row(r: dict) -> str:
    """One row under table_header: area, name, value, unit, the same-run baseline, the ratio, the note."""
    base = r.get("baseline")
    ratio = r.get("ratio")
    return (f"{r.get('area', ''):<10} {r.get('name', ''):<44} {_num(r.get('value')):>12} {r.get('unit', ''):<10} "
            f"{_num(base) if base is not None else '':>12} {f'{ratio:.2f}x' if ratio is not None else '':>8}  "
            f"{r.get('note', '')}")


def _num(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)
