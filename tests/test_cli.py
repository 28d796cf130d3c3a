"""The abs-env command line: every subcommand runs and prints what it promises."""

import pytest

from abs_env.cli import main


@pytest.mark.parametrize("argv, expect", [
    (["scenarios"], "straight_dry"),
    (["params"], "wheel_inertia"),
    (["tires"], "burckhardt"),
    (["validate", "static", "symmetry"], "passed, 0 failed"),
])
def test_commands_print_their_tables(argv, expect, capsys):
    main(argv)
    assert expect in capsys.readouterr().out


def test_bad_arguments_are_rejected(capsys):
    with pytest.raises(SystemExit):
        main(["validate", "nonsense"])
    assert "valid:" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["bench", "gpu"])


def test_tires_plot_writes_the_curves_and_refuses_a_missing_folder(tmp_path, capsys):
    main(["tires", "--plot", str(tmp_path / "curves.png")])
    assert "Curves written to" in capsys.readouterr().out
    assert (tmp_path / "curves.png").stat().st_size > 10000
    with pytest.raises(SystemExit):
        main(["tires", "--plot", str(tmp_path / "missing" / "curves.png")])
    assert "--plot" in capsys.readouterr().err


def test_paper_report_writes_its_files(tmp_path, capsys):
    main(["paper", "--seeds", "1", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert "vx RMSE" in out and "38,569" in out
    assert "| paper | 0 | 0 | 11 | vx, vy |" in out and "| observable | 0.05 | 0.15 | 13 | none |" in out
    for name in ("summary.md", "paper_plant.png", "paper_estimates.png"):
        assert (tmp_path / name).stat().st_size > 1000


def test_bench_prints_the_machine_speed_beside_its_table(monkeypatch, capsys):
    from abs_env import bench

    assert bench.python_loop_s(10**6) > bench.python_loop_s(10**3)  # it times the loop it is given
    monkeypatch.setattr(bench, "bench_plant", lambda repeats: [])  # the table itself is tested elsewhere
    monkeypatch.setattr(bench, "python_loop_s", lambda: 1.25)
    main(["bench", "plant", "--repeats", "1"])
    assert "10^7 integer additions took 1.25 s before the benchmark and 1.25 s after" in capsys.readouterr().out


def test_estimator_bench_prints_the_counted_flops_against_the_paper(monkeypatch, capsys):
    from estimators import bench as estimator_bench

    monkeypatch.setattr(estimator_bench, "run", lambda repeats: [])  # the timing table is tested elsewhere
    main(["bench", "estimator", "--repeats", "1"])
    out = capsys.readouterr().out
    assert "| sqrt_step literal, paper measurements (n=13, p=7, q=13) | 18,848 |" in out and "| 38,569 |" in out
    assert "| 25,000 |" in out
