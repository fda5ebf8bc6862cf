"""`spgc log ...` end to end on real files (in process, through the real argparse CLI)."""

from __future__ import annotations

import pytest

from spgc_drone.cli import main
from spgc_drone.log.synthetic import write_synthetic_run


def test_info_lists_topics_and_metadata(tmp_path, capsys):
    src = write_synthetic_run(tmp_path, 0.3, mavlink=False)
    assert main(["info", str(tmp_path), "--events"]) == 0  # a directory means its newest log
    out = capsys.readouterr().out
    assert str(src.path) in out and "/control/position" in out and "spgc.signals.ControlPosition" in out
    assert "tracking start" in out and "complete" in out


def test_plot_writes_the_four_figures(tmp_path, capsys):
    src = write_synthetic_run(tmp_path, 0.5, mavlink=False)
    assert main(["log", "plot", str(src.path), "-o", str(tmp_path / "fig")]) == 0
    pngs = sorted(p.name.rsplit("_", 1)[1] for p in (tmp_path / "fig").glob("*.png"))
    assert pngs == ["controls.png", "errors.png", "tracking.png", "views.png"]
    assert all(p.stat().st_size > 10_000 for p in (tmp_path / "fig").glob("*.png"))


def test_compare_and_export(tmp_path, capsys):
    a = write_synthetic_run(tmp_path, 0.4, name="a")
    b = write_synthetic_run(tmp_path, 0.4, name="b", violation_at=0.2)
    assert (
        main(
            [
                "log",
                "compare",
                str(a.path),
                str(b.path),
                "--labels",
                "good,bad",
                "--plot",
                str(tmp_path / "cmp.png"),
            ]
        )
        == 1
    )
    assert (tmp_path / "cmp.png").exists()
    assert main(["log", "export", str(a.path), "-o", str(tmp_path / "exp")]) == 0
    out = capsys.readouterr().out
    assert "frames)" in out and (tmp_path / "exp" / "truth.csv").exists()


def test_compare_with_an_incomplete_run_exits_5_as_its_help_says(tmp_path, capsys):
    good = write_synthetic_run(tmp_path, 0.4, name="good")
    data = good.path.read_bytes()
    cut = tmp_path / "cut" / "cut.mcap"
    cut.parent.mkdir()
    cut.write_bytes(data[: len(data) // 2])  # a killed run: INCOMPLETE, never PASS
    assert main(["log", "compare", str(good.path), str(cut)]) == 5
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(["log", "--help"])
    listed = " ".join(capsys.readouterr().out.split())  # argparse wraps the help: compare it word by word
    assert "compare two or more runs side by side; exit status 1 if any failed, else 5 if any is incomplete" in listed
    assert "report safety and performance report; exit status 0 PASS, 1 FAIL, 5 INCOMPLETE" in listed


def test_export_of_a_topic_the_log_lacks_is_refused_naming_it(tmp_path, capsys):
    src = write_synthetic_run(tmp_path, 0.3, mavlink=False)
    out = tmp_path / "csv"
    assert main(["log", "export", str(src.path), "--format", "csv", "--topics", "/control/position,/nope",
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--topics: no topic '/nope' in this log; it has " in err and "/control/position" in err
    assert not out.exists()  # nothing half-written
    assert main(["log", "export", str(src.path), "--format", "csv", "--topics", "/control/position",
                 "-o", str(out)]) == 0
    assert [p.name for p in out.iterdir()] == ["control_position.csv"]


def test_info_lines_its_values_up_in_one_column(tmp_path, capsys):
    src = write_synthetic_run(tmp_path, 0.3, mavlink=False)
    assert main(["log", "info", str(src.path)]) == 0
    head = capsys.readouterr().out.split("\n\n")[0].splitlines()  # the key-value block before the topic table
    assert len(head) >= 4 and head[0].startswith("file ")
    columns = {len(line) - len(line.split(maxsplit=1)[1]) for line in head}
    assert len(columns) == 1, head


@pytest.mark.parametrize("command", ["plot", "export"])
def test_an_output_folder_that_is_a_file_is_named_as_such(tmp_path, capsys, command):
    src = write_synthetic_run(tmp_path, 0.3, mavlink=False)
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    assert main(["log", command, str(src.path), "-o", str(a_file)]) == 2
    assert capsys.readouterr().err == f"spgc: {a_file}: -o: expected a folder for the files, found a file\n"


def test_export_of_a_log_that_holds_no_message_writes_nothing_and_says_so(tmp_path, capsys):
    src = write_synthetic_run(tmp_path, 0.3, mavlink=True)
    stub = tmp_path / "stub" / "stub.mcap"
    stub.parent.mkdir()
    stub.write_bytes(src.path.read_bytes()[:100])  # killed before its first chunk
    out = tmp_path / "out"
    assert main(["log", "export", str(stub), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"spgc: {stub}: nothing to export: the log holds no messages; the log is truncated: ")
    assert not out.exists()


def test_compare_names_runs_by_mission_then_what_tells_them_apart(tmp_path, capsys):
    from spgc_drone.log.report import run_labels

    a = write_synthetic_run(tmp_path / "a", 0.3, name="paper_world_1")
    b = write_synthetic_run(tmp_path / "b", 0.3, name="hover")
    c = write_synthetic_run(tmp_path / "c", 0.3, name="hover")
    assert main(["log", "compare", str(a.path), str(b.path), str(c.path)]) == 0
    header = capsys.readouterr().out.splitlines()[0].split()
    assert header == ["paper_world_1", "hover", "(2)", "hover", "(3)"]  # one name twice, nothing else differs
    at = "2026-12-18T01:04:50.678645+00:00"
    flown = [{"name": "hover", "controller_name": "spgc (default)", "wall_start_utc": at},
             {"name": "hover", "controller_name": "se3", "wall_start_utc": at},
             {"name": "hover", "controller_name": "se3", "wall_start_utc": at.replace("01:04", "02:10")},
             {"name": "circle", "controller_name": "se3", "label": "mine"}]
    assert run_labels(flown, ["s"] * 4) == ["hover spgc (default)", "hover se3 01:04:50", "hover se3 02:10:50",
                                            "mine"]
    assert run_labels([{}, {}], ["20261218T010450.680453Z_a", "b"]) == ["20261218T010450.680453Z_a", "b"]
