"""Bad input through the real CLI (`spgc plan`, `spgc fly`, `spgc demo` as subprocesses).

Every case must end in one line naming the file, line and key (or the flag), with exit 2 (bad mission file or
flag) or 3 (plan refused), no traceback, and no log file. The mission corpus is tests/bad_inputs/*.yaml: each
file states what it breaks, its exit code and its expected message in its first three comment lines. Cases that
need bytes, size or a file system (binary, UTF-16, 50 MB, a full or read-only log folder) are made here.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from conftest import GOOD_MISSION as GOOD

from spgc_drone.control.config import PRESETS as CONTROLLER_PRESETS

CORPUS = Path(__file__).resolve().parent / "bad_inputs"
SPGC = [sys.executable, "-m", "spgc_drone"]
PRESETS = ", ".join(sorted(CONTROLLER_PRESETS))  # how argparse lists the choices


def corpus_cases() -> list[tuple[str, str, int, str]]:
    """(case id, file, exit code, expected text after the file name) from each corpus file's header."""
    out = []
    for path in sorted(CORPUS.glob("*.yaml")):
        head = path.read_text().splitlines()[:3]
        code = int(re.fullmatch(r"# expect-exit: (\d)", head[1])[1])
        expect = re.fullmatch(r"# expect: (.*)", head[2])[1]
        out.append((path.stem, str(path), code, str(path) + expect))
    return out


def _namespace_cmd() -> list[str] | None:
    """`unshare` options that give a private mount namespace here (root, or a user namespace), else None."""
    if shutil.which("unshare") is None:
        return None
    for opts in (["-m"], ["-r", "-m"]):
        ok = subprocess.run(["unshare", *opts, "sh", "-c", "mount -t tmpfs tmpfs /mnt 2>/dev/null"],
                            capture_output=True).returncode == 0
        if ok:
            return ["unshare", *opts]
    return None


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, tuple[int, str, str, Path]]:
    """Every case run once, four at a time: case id -> (exit code, stdout, stderr, its working folder)."""
    root = tmp_path_factory.mktemp("bad_inputs")
    good = root / "good.yaml"
    good.write_text(GOOD)
    gen = root / "generated"
    gen.mkdir()
    (gen / "binary.yaml").write_bytes(b"version: 1\n\x00\x01\x02\xff\xfe binary \x89PNG\r\n")
    (gen / "utf16_no_bom.yaml").write_bytes(GOOD.encode("utf-16-le"))
    (gen / "utf16_bom.yaml").write_bytes(GOOD.encode("utf-16"))  # with a byte-order mark: a valid YAML file
    obstacle = "    - {type: sphere, center: [2.0, 9.0, 3.0], radius: 0.05}\n"
    head, tail = GOOD.split("  obstacles:\n")
    (gen / "obstacles_50mb.yaml").write_text(head + "  obstacles:\n" + obstacle * 850_000 + tail)
    (gen / "obstacles_6000.yaml").write_text(head + "  obstacles:\n" + obstacle * 6000 + tail)
    (root / "a_file").write_text("")
    (gen / "log_dir_file.yaml").write_text(GOOD + f"logging: {{dir: {root / 'a_file'}}}\n")

    cmds: dict[str, list[str]] = {}
    for case, path, _, _ in corpus_cases():
        cmds[f"plan:{case}"] = [*SPGC, "plan", path]
        cmds[f"fly:{case}"] = [*SPGC, "fly", path]
    for name in ("binary", "utf16_no_bom", "obstacles_50mb", "obstacles_6000", "utf16_bom"):
        cmds[f"plan:{name}"] = [*SPGC, "plan", str(gen / f"{name}.yaml")]
    for name in ("binary", "obstacles_50mb"):
        cmds[f"fly:{name}"] = [*SPGC, "fly", str(gen / f"{name}.yaml")]
    cmds["fly:log_dir_file"] = [*SPGC, "fly", str(gen / "log_dir_file.yaml")]
    cmds["fly:--log-dir under a file"] = [*SPGC, "fly", str(good), "--log-dir", str(root / "a_file" / "logs")]
    cmds["fly:--preset foo"] = [*SPGC, "fly", str(good), "--preset", "foo"]
    cmds["demo:--preset foo"] = [*SPGC, "demo", "--preset", "foo"]
    cmds["fly:--connect banana"] = [*SPGC, "fly", str(good), "--connect", "banana://x"]
    cmds["fly:--margin-threshold 2"] = [*SPGC, "fly", str(good), "--margin-threshold", "2"]
    cmds["plan:--eps nan"] = [*SPGC, "plan", str(good), "--eps", "nan"]
    cmds["plan:--png missing folder"] = [*SPGC, "plan", str(good), "--png", str(root / "missing" / "x.png")]
    cmds["replay:--preset foo"] = [*SPGC, "replay", str(root / "none.mcap"), "--preset", "foo"]
    cmds["campaign:--jobs 0"] = [*SPGC, "campaign", str(good), "--jobs", "0"]
    cmds["bench:unknown area"] = [*SPGC, "bench", "no_such_area"]
    if os.geteuid() != 0:  # permissions bind a non-root user: a plain read-only folder
        ro = root / "read_only"
        ro.mkdir()
        ro.chmod(0o555)
        cmds["fly:read-only folder"] = [*SPGC, "fly", str(good), "--log-dir", str(ro)]
    ns = _namespace_cmd()
    if ns is not None:  # a real read-only and a real full file system, private to the one command
        mnt = root / "mnt"
        mnt.mkdir()
        fly = " ".join([*SPGC, "fly", str(good), "--log-dir"])
        cmds["fly:read-only log dir"] = [*ns, "sh", "-c", f"mount -t tmpfs -o ro,size=1m tmpfs {mnt} && "
                                         f"exec {fly} {mnt}"]
        cmds["fly:full log dir"] = [*ns, "sh", "-c", f"mount -t tmpfs -o size=256k tmpfs {mnt} && "
                                    f"(dd if=/dev/zero of={mnt}/fill bs=4k 2>/dev/null; true) && exec {fly} {mnt}"]
        cmds["fly:log dir without room"] = [*ns, "sh", "-c", f"mount -t tmpfs -o size=8m tmpfs {mnt} && "
                                            f"exec {fly} {mnt}"]

    def run(item):
        key, cmd = item
        cwd = root / "cwd" / re.sub(r"[^\w.-]", "_", key)
        cwd.mkdir(parents=True)
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=300)
        return key, (p.returncode, p.stdout, p.stderr, cwd)

    with ThreadPoolExecutor(max_workers=4) as pool:
        out = dict(pool.map(run, cmds.items()))
    out["_namespace"] = (0 if ns else 1, "", "", root)
    return out


def check(runs, key: str, code: int, expect: str) -> None:
    rc, out, err, cwd = runs[key]
    assert "Traceback" not in out + err, f"{key}: {err}"
    assert rc == code, f"{key}: exit {rc}, stderr {err!r}"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert any(expect in ln for ln in lines), f"{key}: {expect!r} not in {err!r}"
    prefix = f"spgc {key.split(':')[0]}: "  # every command names itself first, as argparse's usage errors do
    assert any(ln.startswith(prefix) and expect in ln for ln in lines), f"{key}: no line starts {prefix!r}: {err!r}"
    assert not list(cwd.rglob("*.mcap")), f"{key}: a log was written"


@pytest.mark.parametrize("case,path,code,expect", corpus_cases(), ids=[c[0] for c in corpus_cases()])
@pytest.mark.parametrize("command", ["plan", "fly"])
def test_corpus_file_is_one_line_error(runs, command, case, path, code, expect):
    check(runs, f"{command}:{case}", code, expect)


GENERATED = [
    ("plan:binary", 2, "binary.yaml:2: (top level): expected a YAML text file (UTF-8, or UTF-16 with a byte-order "
     "mark), found binary data (byte 0xff at offset 14)"),
    ("fly:binary", 2, "binary.yaml:2: (top level): expected a YAML text file"),
    ("plan:utf16_no_bom", 2, "utf16_no_bom.yaml:1: (top level): expected a YAML text file (UTF-8, or UTF-16 with "
     "a byte-order mark), found a NUL byte at offset 1 (UTF-16 without a byte-order mark?)"),
    ("plan:obstacles_50mb", 2, "obstacles_50mb.yaml: (top level): expected a mission file of at most 2 MB "
     "(generate large worlds with world.generator), found 51.0 MB"),
    ("fly:obstacles_50mb", 2, "obstacles_50mb.yaml: (top level): expected a mission file of at most 2 MB"),
    ("plan:obstacles_6000", 2, "obstacles_6000.yaml:7: world.obstacles: expected at most 5000 obstacles in a world "
     "(listed and generated), found 6001"),
    ("fly:log_dir_file", 2, "log_dir_file.yaml:11: logging.dir: expected a folder for the flight log, found a file"),
    ("fly:--log-dir under a file", 2, "spgc fly: --log-dir: expected a folder that can be created, found"),
    ("fly:--preset foo", 2, f"argument --preset: expected one of {PRESETS}, found 'foo'"),
    ("demo:--preset foo", 2, f"argument --preset: expected one of {PRESETS}, found 'foo'"),
    ("fly:--connect banana", 2, "argument --connect: expected a MAVLink URL: udpin://HOST:PORT"),
    ("fly:--margin-threshold 2", 2, "argument --margin-threshold: expected a number in [0, 1), found 2"),
    ("plan:--eps nan", 2, "argument --eps: expected a finite number > 0, found nan"),
    ("plan:--png missing folder", 2, "spgc plan: --png: expected a file in an existing folder, found"),
    ("replay:--preset foo", 2, f"argument --preset: expected one of {PRESETS}"),
    ("campaign:--jobs 0", 2, "argument --jobs: expected an integer >= 1, found 0"),
    ("bench:unknown area", 2, "spgc bench: expected areas among arm, batch,"),
]


@pytest.mark.parametrize("key,code,expect", GENERATED, ids=[g[0] for g in GENERATED])
def test_generated_input_is_one_line_error(runs, key, code, expect):
    check(runs, key, code, expect)


FILESYSTEM = [
    ("fly:read-only log dir", "spgc fly: --log-dir: expected a writable folder, found", "not writable (Read-only"),
    ("fly:full log dir", "spgc fly: --log-dir: expected a writable folder, found", "full (No space left on device)"),
    ("fly:log dir without room", "spgc fly: --log-dir: expected 50 MB free for this flight's log, found", "MB in"),
]


@pytest.mark.parametrize("key,expect,tail", FILESYSTEM, ids=[f[0] for f in FILESYSTEM])
def test_log_folder_checked_before_flight(runs, key, expect, tail):
    if runs["_namespace"][0]:
        pytest.skip("no private mount namespace here (unshare -m or -r -m) for a read-only or full file system")
    check(runs, key, 2, expect)
    assert tail in runs[key][2]
    assert "simulator started" not in runs[key][1]


def test_read_only_folder_refused_for_a_user(runs):
    if "fly:read-only folder" not in runs:
        pytest.skip("running as root: permissions do not stop root (the read-only mount case covers it)")
    check(runs, "fly:read-only folder", 2, "spgc fly: --log-dir: expected a writable folder, found")


def test_utf16_with_byte_order_mark_is_read_as_text(runs):
    rc, out, err, _ = runs["plan:utf16_bom"]
    assert rc == 0, err
    assert "certified" in out
