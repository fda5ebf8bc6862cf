"""A corpus of broken log files, made here from a real recorder log: each gets its expected message from
`spgc log info|report|plot|recover`, the right exit status, and never a traceback or a junk output."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from spgc_drone.cli import main
from spgc_drone.log.reader import open_log
from spgc_drone.log.scan import open_file
from spgc_drone.log.synthetic import write_synthetic_run


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("broken")
    src = write_synthetic_run(d, duration=3.5, seed=2).path  # chunks closed every simulated second
    data = src.read_bytes()
    chunks = open_file(src).chunks
    assert len(chunks) >= 4
    cut = chunks[2].record + 100  # inside chunk 2's record
    files = {
        "truncated": data[:cut],
        "zeroed": data[: chunks[2].record] + bytes(len(data) - chunks[2].record),  # a tail of zeros
        "stub": data[: 8 + 9 + int.from_bytes(data[9:17], "little")],  # magic and header: killed at once
        "empty": b"",
        "not_mcap": b"time,x,y\n0.0,1.0,2.0\n",
        "damaged_chunk": bytearray(data),  # summary intact, one chunk's compressed bytes overwritten
    }
    start = chunks[1].record + 60
    files["damaged_chunk"][start : start + 400] = bytes(400)
    out = {"complete": src}
    for name, blob in files.items():
        path = d / f"{name}.mcap"
        path.write_bytes(bytes(blob))
        out[name] = path
    out["_cut"] = Path(str(cut))
    out["_chunk2"] = Path(str(chunks[2].record))
    return out


# name -> (info exit, message expected from info / the stderr line)
EXPECTED = {
    "truncated": r"truncated at byte \d+ in chunk 2: the chunk record needs \d+ bytes, the file has 100",
    "zeroed": r"no MCAP record at byte \d+ after chunk 1 \(opcode 0x00\): the rest of the file is damaged",
    "stub": r"the file ends at byte 41 after 0 chunk\(s\) with no summary or footer",
    "empty": r"empty\.mcap: not an MCAP file \(the file is empty: 0 bytes\)",
    "not_mcap": r"not_mcap\.mcap: not an MCAP file \(the first 8 bytes are not the MCAP magic\)",
    "damaged_chunk": r"damaged_chunk\.mcap: chunk 1 at byte \d+ does not decompress \(.*\): the file is damaged there",
}


def _run(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


def _one_line_error(code: int, err: str, pattern: str) -> None:
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("spgc: "), err
    assert re.search(pattern, lines[0]), lines[0]


def test_reasons_name_the_byte_and_the_chunk(corpus):
    assert str(open_file(corpus["truncated"]).stopped).startswith(f"truncated at byte {corpus['_chunk2']} in chunk 2")
    zeroed = open_file(corpus["zeroed"])
    assert zeroed.stopped.startswith(f"no MCAP record at byte {corpus['_chunk2']} after chunk 1")
    assert len(zeroed.chunks) == 2  # every chunk before the damage is still read


@pytest.mark.parametrize("name", ["truncated", "zeroed", "stub"])
def test_info_prints_the_real_reason(corpus, capsys, name):
    code, out, _ = _run(["log", "info", str(corpus[name])], capsys)
    assert code == 0
    state = next(line for line in out.splitlines() if line.startswith("state"))
    assert re.search("TRUNCATED: " + EXPECTED[name], state), state


@pytest.mark.parametrize("name", ["empty", "not_mcap"])
@pytest.mark.parametrize("command", ["info", "report", "plot", "recover", "export"])
def test_not_a_log_is_one_line_and_exit_2(corpus, capsys, tmp_path, name, command):
    extra = ["-o", str(tmp_path / "out")] if command in ("plot", "recover", "export") else []
    code, _, err = _run(["log", command, str(corpus[name]), *extra], capsys)
    _one_line_error(code, err, EXPECTED[name])
    assert not (tmp_path / "out").exists()


def test_plot_of_a_stub_fails_and_writes_nothing(corpus, capsys, tmp_path):
    out = tmp_path / "figs"
    code, _, err = _run(["log", "plot", str(corpus["stub"]), "-o", str(out)], capsys)
    _one_line_error(code, err, r"nothing to plot: no /truth, /reference or /control/position messages; "
                               r"the log is truncated: " + EXPECTED["stub"])
    assert not out.exists()


def test_recover_of_a_stub_refuses_and_writes_nothing(corpus, capsys, tmp_path):
    out = tmp_path / "r.mcap"
    code, _, err = _run(["log", "recover", str(corpus["stub"]), "-o", str(out)], capsys)
    _one_line_error(code, err, r"nothing to recover \(" + EXPECTED["stub"])
    assert not out.exists()


@pytest.mark.parametrize("name", ["truncated", "zeroed"])
def test_recover_says_why_and_saves_the_chunks_before_the_damage(corpus, capsys, tmp_path, name):
    out = tmp_path / f"{name}.recovered.mcap"
    code, text, _ = _run(["log", "recover", str(corpus[name]), "-o", str(out)], capsys)
    assert code == 0
    assert re.search(r"was truncated \(" + EXPECTED[name], text), text
    whole, saved = open_log(corpus["complete"]), open_log(out)
    assert saved.complete and 0 < saved.message_count < whole.message_count
    n = saved.topics["/truth"].count
    assert list(saved.series("/truth")["t"]) == list(whole.series("/truth")["t"][:n])


@pytest.mark.parametrize("name", ["truncated", "zeroed", "stub"])
def test_report_on_a_truncated_log_is_never_a_pass(corpus, capsys, name):
    code, out, _ = _run(["log", "report", str(corpus[name])], capsys)
    assert code in (1, 5)  # FAIL, or INCOMPLETE where the report has it
    assert "TRUNCATED" in out and "PASS" not in out.split("VERDICT")[-1][:12]


@pytest.mark.parametrize("command", ["report", "plot"])
def test_a_damaged_chunk_in_a_complete_file_is_one_line_and_exit_2(corpus, capsys, tmp_path, command):
    extra = ["-o", str(tmp_path / "out")] if command == "plot" else []
    code, _, err = _run(["log", command, str(corpus["damaged_chunk"]), *extra], capsys)
    _one_line_error(code, err, EXPECTED["damaged_chunk"])
    assert not (tmp_path / "out").exists()
