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
    from spgc_drone import bench as package

    rows = []
    names = sorted(m.name for m in pkgutil.iter_modules(package.__path__))
    unknown = [a for a in args.areas if a not in names]
    if unknown:
        print(f"spgc bench: expected areas among {', '.join(names)}, found {', '.join(unknown)}", file=sys.stderr)
        return 2
    for name in names:
        if args.areas and name not in args.areas:
            continue
        print(f"running {name} ...", file=sys.stderr, flush=True)
        module = importlib.import_module(f"{package.__name__}.{name}")
        try:
            rows.extend(module.run(quick=args.quick))
        except Exception as exc:  # a broken benchmark must not hide the others' figures
            rows.append({"area": name, "name": "FAILED", "value": float("nan"), "unit": "", "note": repr(exc)})
    print(format_table(rows))
    return 0


def format_table(rows: list[dict]) -> str:
    header = f"{'area':<10} {'benchmark':<44} {'value':>12} {'unit':<10} {'baseline':>12} {'ratio':>8}  note"
    lines = [header, "-" * len(header)]
    for r in rows:
        base = r.get("baseline")
        ratio = r.get("ratio")
        lines.append(
            f"{r.get('area', ''):<10} {r.get('name', ''):<44} {_num(r.get('value')):>12} {r.get('unit', ''):<10} "
            f"{_num(base) if base is not None else '':>12} {f'{ratio:.2f}x' if ratio is not None else '':>8}  "
            f"{r.get('note', '')}"
        )
    return "\n".join(lines)


def _num(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)
