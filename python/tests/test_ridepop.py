"""The Python module against the CLI (bit for bit), its input forms, its errors, pymoo, and
the GIL being released during a long evaluation."""

import csv
import os
import subprocess
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import ridepop

ROOT = Path(__file__).resolve().parents[2]
CLI = os.environ.get("RIDEPOP_BIN", str(ROOT / "target" / "release" / "ridepop"))
DESIGNS = {"k_s": [11750.0, 23500.0, 30000.5], "c_s": [1049.0, 700.0, 420.25]}
SCENARIO = dict(speeds_kmh=[60.0, 90.0], road_seeds=[0, 3], duration=1.0, backend="cpu")


@pytest.fixture(scope="module")
def cli_rows(tmp_path_factory):
    if not Path(CLI).exists():
        pytest.fail(f"build the CLI first (cargo build --release): {CLI} is missing")
    d = tmp_path_factory.mktemp("cli")
    designs = d / "d.csv"
    designs.write_text("k_s,c_s\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(*DESIGNS.values())))
    out = d / "out.csv"
    subprocess.run(
        [CLI, "evaluate", "--designs", str(designs), "--speed", "60,90", "--road-seed", "0,3",
         "--duration", "1", "--backend", "cpu", "--out", str(out), "--quiet"],
        check=True, capture_output=True,
    )
    with open(out) as f:
        return list(csv.DictReader(f))


def test_evaluate_equals_the_cli_to_the_last_bit(cli_rows):
    rows = ridepop.evaluate(DESIGNS, **SCENARIO)
    assert list(rows) == list(cli_rows[0])
    assert len(rows["a_wh"]) == len(cli_rows) == 3 * 2 * 2
    for i, r in enumerate(cli_rows):
        for name, text in r.items():
            v = rows[name][i]
            if name == "feasible":
                assert bool(v) == (text == "true")
            else:
                assert float(v) == float(text), (name, i, v, text)


def test_every_input_form_gives_the_same_rows():
    base = ridepop.evaluate(DESIGNS, **SCENARIO)
    structured = np.array(list(zip(*DESIGNS.values())), dtype=[("k_s", "f8"), ("c_s", "f8")])
    for form in [structured, {k: np.array(v) for k, v in DESIGNS.items()}]:
        rows = ridepop.evaluate(form, **SCENARIO)
        assert np.array_equal(rows["a_wh"], base["a_wh"])
    pd = pytest.importorskip("pandas")
    frame = pd.DataFrame(DESIGNS)
    out = ridepop.evaluate(frame, as_frame=True, **SCENARIO)
    assert list(out.columns) == list(base) and np.array_equal(out["a_wh"].to_numpy(), base["a_wh"])
    # Scalars for speeds and seeds; extra columns are carried through.
    one = ridepop.evaluate({"k_s": [20000.0], "name": ["x"]}, speeds_kmh=80, road_seeds=1, duration=0.5, backend="cpu")
    assert one["name"].tolist() == ["x"] and one["road_seed"].tolist() == [1]


def test_a_measured_road_profile_drives_the_runs():
    x, z = ridepop.road("bump", length=50.0)
    a = ridepop.evaluate({"k_s": [20000.0]}, road_profile=(x, z), duration=1.0, backend="cpu")
    b = ridepop.evaluate({"k_s": [20000.0]}, road="bump", duration=1.0, backend="cpu")
    assert np.allclose(a["a_wh"], b["a_wh"], rtol=1e-12)


def test_bad_profiles_and_negative_counts_are_named_in_the_callers_terms():
    # The profile travels as a temporary CSV; its errors name the array element, not the file.
    with pytest.raises(ValueError, match=r"^road_profile z\[1\]: `nan` is not a finite number"):
        ridepop.evaluate({"k_s": [2e4]}, road_profile=([0, 0.005, 0.01], [0, np.nan, 0]), duration=0.001, backend="cpu")
    with pytest.raises(ValueError, match=r"^road_profile x\[0\]: x starts at 1 m"):
        ridepop.evaluate({"k_s": [2e4]}, road_profile=([1, 2, 3], [0, 0, 0]), duration=0.001, backend="cpu")
    # A negative count or seed says which argument, where the extension's OverflowError did not.
    with pytest.raises(ValueError, match=r"^road_seeds\[1\] = -1 is not valid"):
        ridepop.evaluate({"k_s": [2e4]}, road_seeds=[3, -1], duration=0.1, backend="cpu")
    with pytest.raises(ValueError, match=r"^generations = -1 is not valid"):
        ridepop.optimize(generations=-1)
    with pytest.raises(ValueError, match=r"^pop = -3 is not valid"):
        ridepop.problem("zdt1", pop=-3)
    with pytest.raises(ValueError, match=r"^road_seed = -1 is not valid"):
        ridepop.simulate({"k_s": 2e4}, road_seed=-1, duration=0.1)
    with pytest.raises(ValueError, match=r"^seed = -1 is not valid"):
        ridepop.road("iso8608", seed=-1)


def test_wrong_values_are_refused_naming_the_keyword_not_cast():
    # The extension's TypeError/OverflowError named no argument, and int(1.5) took seed 1.
    cases = [
        (dict(road_seeds=[0, 1.5]), r"^road_seeds\[1\] = 1.5 is not valid: expected an integer"),
        (dict(road_seeds=2**70), r"^road_seeds = 1180591620717411303424 is not valid"),
        (dict(linear="no"), r"^linear = 'no' is not valid: expected True or False"),
        (dict(duration="long"), r"^duration = 'long' is not valid: expected a number"),
    ]
    for kwargs, message in cases:
        with pytest.raises(ValueError, match=message):
            ridepop.evaluate({"k_s": [2e4]}, backend="cpu", **kwargs)
    with pytest.raises(ValueError, match=r"^designs row 1, column `k_s`: 'stiff' is not a number"):
        ridepop.evaluate({"k_s": ["20000", "stiff"]}, backend="cpu")
    for column, kind in (([True, False], "bool"), (np.array([2e4 + 1j]), "complex128")):
        with pytest.raises(ValueError, match=rf"^designs column `k_s` holds {kind} values"):
            ridepop.evaluate({"k_s": column}, backend="cpu")
    with pytest.raises(ValueError, match=r"^seed = 1.5 is not valid"):
        ridepop.optimize(seed=1.5)
    with pytest.raises(ValueError, match=r"^speed_kmh = 'fast' is not valid: expected a number"):
        ridepop.simulate({"k_s": 2e4}, speed_kmh="fast")
    with pytest.raises(ValueError, match=r"^design\['k_s'\] = \[1, 2\] is not valid"):
        ridepop.simulate({"k_s": [1, 2]})
    with pytest.raises(ValueError, match=r"^seed = 2.5 is not valid"):
        ridepop.road("iso8608", seed=2.5)
    # The library's messages name CLI flags; a Python caller reads the keyword.
    with pytest.raises(ValueError, match=r"^pop = 1 is not valid: expected an even number from 4 to 2000000 for NSGA-II"):
        ridepop.optimize(pop=1)
    with pytest.raises(ValueError, match=r"\(use dt = 1.0e-3 or smaller\)$"):
        ridepop.evaluate({"k_s": [2e4]}, dt=0.1, duration=0.2, backend="cpu")
    # Too few profile rows was an OSError naming the temporary file.
    with pytest.raises(ValueError, match=r"^road_profile: 1 data row: a road file needs at least 2"):
        ridepop.evaluate({"k_s": [2e4]}, road_profile=([0.0], [0.0]), duration=0.1, backend="cpu")
    # An integral float is a count, a scalar is a one-item list, and None is the default.
    front = ridepop.problem("zdt1", algorithm="nsga3", partitions=4, pop=20.0, generations=2, seed=None)
    assert front["f"].shape[1] == 2


def test_simulate_names_its_own_speed_keyword():
    # It said "speeds_kmh = [-3.0]", evaluate's keyword, for simulate's speed_kmh.
    for bad in (-3.0, 0.0, 2000.0, float("nan")):
        with pytest.raises(ValueError, match=r"^speed_kmh = .* is not valid: expected a speed in \(0, 1000\] km/h$"):
            ridepop.simulate({}, speed_kmh=bad, duration=0.1)


def test_a_population_or_archive_the_algorithm_cannot_run_is_named_as_the_keyword():
    with pytest.raises(ValueError, match=r"^pop = 2 is not valid: expected a number from 4 .* for NSGA-III"):
        ridepop.problem("dtlz2", algorithm="nsga3", pop=2, generations=1)
    with pytest.raises(ValueError, match=r"^archive = 0 is not valid: expected 1 to 2000000"):
        ridepop.problem("zdt1", algorithm="mopso-cd", pop=10, archive=0, generations=1)
    for bad in (1.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match=r"^inertia = .* is not valid: expected a number from 0 to below 1"):
            ridepop.problem("tnk", algorithm="mopso-cd", pop=10, inertia=bad, generations=1)
    with pytest.raises(ValueError, match=r"^inertia = '0.3' is not valid: expected a number"):
        ridepop.problem("tnk", algorithm="mopso-cd", pop=10, inertia="0.3", generations=1)
    # Too many reference directions: refused before the run, in the keyword's terms.
    with pytest.raises(ValueError, match=r"^partitions = \[30\] is not valid: expected at most 1000000 reference directions, and in 7 objectives it gives 1947792"):
        ridepop.problem("dtlz2", objectives=7, algorithm="nsga3", pop=50, partitions=30, generations=1)
    with pytest.raises(ValueError, match=r"^partitions = \[30, 2\] is not valid: expected at most"):
        ridepop.optimize(algorithm="nsga3", pop=50, partitions=[30, 2], generations=1, duration=0.1)


def test_the_inertia_keyword_is_the_clis_flag():
    run = lambda **kw: ridepop.problem("tnk", algorithm="mopso-cd", pop=20, generations=10, seed=7, **kw)["f"]
    np.testing.assert_array_equal(run(inertia=0.4), run())
    assert not np.array_equal(run(inertia=0.3), run())


def test_initial_designs_start_the_run():
    # Points of ZDT1's Pareto front (x1 in [0, 1], the rest 0) are never dominated, so all
    # are in the front a generation later; an earlier result's x feeds the next run.
    seeds = np.zeros((3, 30))
    seeds[:, 0] = [0.0, 0.5, 1.0]
    x = ridepop.problem("zdt1", pop=12, generations=1, initial=seeds)["x"]
    for s in seeds:
        assert any(np.array_equal(s, row) for row in x)
    earlier = ridepop.optimize(pop=8, generations=1, duration=0.5, backend="cpu")
    again = ridepop.optimize(pop=8, generations=1, duration=0.5, backend="cpu", initial=earlier["x"])
    assert again["x"].shape[1] == len(again["variables"])
    with pytest.raises(ValueError, match=r"initial design 1, variable 2: 3.5 is not inside its bounds \[0, 3\]"):
        ridepop.problem("bnh", pop=4, generations=1, initial=[[1.0, 3.5]])
    with pytest.raises(ValueError, match="more than the population of 4"):
        ridepop.problem("bnh", pop=4, generations=1, initial=np.ones((5, 2)))
    with pytest.raises(ValueError, match="initial is not valid: expected a 2-D array"):
        ridepop.problem("bnh", pop=4, generations=1, initial=[1.0, 2.0])
    with pytest.raises(ValueError, match="initial is not valid: expected a 2-D array"):
        ridepop.problem("bnh", pop=4, generations=1, initial="x.csv")


def test_a_config_sets_what_the_keywords_leave_out(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text('[scenarios]\nspeeds_kmh = [50.0, 90.0]\n[simulation]\nduration = 0.5\n')
    from_config = ridepop.evaluate({"k_s": [20000.0]}, config=config, backend="cpu")
    assert from_config["speed_kmh"].tolist() == [50.0, 90.0]
    spelled = ridepop.evaluate({"k_s": [20000.0]}, speeds_kmh=[50.0, 90.0], duration=0.5, backend="cpu")
    assert np.array_equal(from_config["a_wh"], spelled["a_wh"])
    # A keyword overrides the config.
    one = ridepop.evaluate({"k_s": [20000.0]}, config=config, speeds_kmh=70.0, backend="cpu")
    assert one["speed_kmh"].tolist() == [70.0]
    # A bad value is named as the keyword that gave it, or as the file's key; both are
    # value errors (an unreadable file is an OSError).
    with pytest.raises(ValueError, match=r"^duration = -1 is not valid: expected > 0 s"):
        ridepop.evaluate({"k_s": [20000.0]}, config=config, duration=-1.0, backend="cpu")
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation]\nduration = -2\n")
    with pytest.raises(ValueError, match=r"bad.toml: config key `simulation.duration` = -2"):
        ridepop.evaluate({"k_s": [20000.0]}, config=bad, backend="cpu")
    with pytest.raises(OSError, match="cannot read config"):
        ridepop.evaluate({"k_s": [20000.0]}, config=tmp_path / "missing.toml", backend="cpu")


def test_precision_f32_is_close_to_f64_and_a_bad_value_is_refused():
    designs = {"k_s": [15000.0, 30000.0], "c_c": [200.0, 1200.0]}
    f64 = ridepop.evaluate(designs, duration=1.0, backend="cpu")
    f32 = ridepop.evaluate(designs, duration=1.0, backend="cpu", precision="f32")
    assert not np.array_equal(f32["a_wh"], f64["a_wh"])
    assert np.allclose(f32["a_wh"], f64["a_wh"], rtol=1e-3)
    with pytest.raises(ValueError, match=r"precision = \"f16\".*\"f32\""):
        ridepop.evaluate(designs, duration=1.0, backend="cpu", precision="f16")


def test_an_edited_road_file_is_read_again(tmp_path):
    # Repeated calls reuse their roads; a road file rewritten in place must not be served stale.
    road = tmp_path / "road.csv"
    config = tmp_path / "c.toml"
    config.write_text(f'[road]\nkind = "file"\nfile = "{road}"\n')
    x, bump = ridepop.road("bump", length=50.0)
    results = []
    for z in (bump, 2.0 * bump, bump):
        road.write_text("x,z\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(x.tolist(), z.tolist())))
        results.append(ridepop.evaluate({"k_s": [20000.0]}, config=config, duration=1.0, backend="cpu")["a_wh"][0])
    assert results[1] != results[0] and results[2] == results[0], results


def test_refused_values_raise_naming_the_column():
    with pytest.raises(ValueError, match=r"column `k_s`.*physical range"):
        ridepop.evaluate({"k_s": [1e150]}, backend="cpu")
    with pytest.raises(ValueError, match=r"did you mean `c_s`"):
        ridepop.evaluate({"c_ss": [700.0]}, backend="cpu")
    with pytest.raises(ValueError, match=r"no parameter column"):
        ridepop.evaluate({"label": ["a"]}, backend="cpu")
    with pytest.raises(ValueError, match=r"dt"):
        ridepop.evaluate({"k_s": [20000.0]}, dt=0.002, backend="cpu")
    with pytest.raises(ValueError, match=r"road"):
        ridepop.evaluate({"k_s": [20000.0]}, road="gravel", backend="cpu")
    with pytest.raises(OSError, match=r"no-such.toml"):
        ridepop.evaluate({"k_s": [20000.0]}, config="no-such.toml", backend="cpu")
    # A nonlinear stiffness on the linear model would be set to 0 without a word.
    with pytest.raises(ValueError, match=r"column `k_tnl` has no effect on the linear model \(`linear`"):
        ridepop.evaluate({"k_tnl": [1000.0]}, linear=True, backend="cpu")
    with pytest.raises(ValueError, match=r"key `k_snl` has no effect on the linear model"):
        ridepop.simulate({"k_snl": 1000.0}, linear=True, duration=0.1)


def test_pymoo_nsga2_drives_the_suspension_problem():
    pytest.importorskip("pymoo")
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize

    from ridepop.pymoo import SuspensionProblem

    problem = SuspensionProblem(duration=2.0, backend="cpu")
    res = minimize(problem, NSGA2(pop_size=40), ("n_gen", 5), seed=1, verbose=False)
    assert res.F is not None and res.F.shape[1] == 7
    assert (res.G <= 0).all(), "the returned front is feasible"


def test_the_pymoo_problem_takes_its_limits_and_defaults_from_the_config(tmp_path):
    pytest.importorskip("pymoo")
    from ridepop.pymoo import SuspensionProblem

    config = tmp_path / "c.toml"
    config.write_text(
        '[constraints]\nmax_a_seat = 0.5\n'
        '[optimize]\nvariables = ["k_s", "c_s"]\nlower = [12000.0, 400.0]\nupper = [30000.0, 900.0]\n'
        'objectives = ["a_wh", "vdv_h"]\n'
    )
    assert ridepop.paper_problem(config)["limits"]["max_a_seat"] == 0.5
    problem = SuspensionProblem(config=config, duration=1.0, backend="cpu")
    assert problem.variables == ["k_s", "c_s"] and problem.objective_names == ["a_wh", "vdv_h"]
    x = np.array([[20000.0, 700.0]])
    out: dict = {}
    problem._evaluate(x, out)
    rows = ridepop.evaluate({"k_s": x[:, 0], "c_s": x[:, 1]}, config=config, duration=1.0, backend="cpu")
    # G is the config's limit, the same feasibility the library reports.
    assert np.isclose(out["G"][0, 0], rows["max_a_seat"][0] / 0.5 - 1.0)
    assert (out["G"][0] <= 0).all() == bool(rows["feasible"][0])


def test_the_pymoo_problem_refuses_unknown_names_and_empty_bounds_when_built():
    pytest.importorskip("pymoo")
    from ridepop.pymoo import SuspensionProblem

    with pytest.raises(ValueError, match=r"^objective `a_whh` is not a metric"):
        SuspensionProblem(objectives=["a_wh", "a_whh"])
    with pytest.raises(ValueError, match=r"^variable `k_z` is not a parameter"):
        SuspensionProblem(variables={"k_z": (1.0, 2.0)})
    with pytest.raises(ValueError, match=r"^variable `k_s` bounds \(2.0, 1.0\) are not valid"):
        SuspensionProblem(variables={"k_s": (2.0, 1.0)})


def test_a_second_thread_runs_while_evaluate_is_in_progress():
    designs = {"k_s": np.linspace(12000.0, 35000.0, 3000)}
    ticks = []
    done = threading.Event()

    def tick():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=tick)
    t.start()
    started = time.perf_counter()
    ridepop.evaluate(designs, duration=10.0, backend="cpu")
    elapsed = time.perf_counter() - started
    done.set()
    t.join()
    during = [x for x in ticks if started < x < started + elapsed]
    assert elapsed > 0.05, "the batch should take a while"
    # With the GIL held the ticker would stall for the whole call.
    assert len(during) > 10, f"{len(during)} ticks in {elapsed:.2f} s"


def test_problem_optimize_and_simulate_mirror_the_cli():
    r = ridepop.problem("dtlz2", objectives=3, algorithm="nsga3", pop=92, generations=60, partitions=[12])
    assert r["f"].shape[1] == 3 and r["x"].shape[1] == 12 and r["igd"] < 0.1
    assert len(r["history"]["generation"]) == 61
    b = ridepop.problem("bnh", pop=40, generations=20)
    out = subprocess.run([CLI, "problem", "bnh", "--pop", "40", "--generations", "20", "--quiet"],
                         check=True, capture_output=True, text=True).stdout
    assert f"hypervolume {b['hypervolume']:.6f}" in out, "the same run as the CLI"
    o = ridepop.optimize(pop=8, generations=2, duration=0.5, backend="cpu")
    assert o["variables"] == ["k_s", "c_s", "k_c", "c_c"] and o["x"].shape[1] == 4
    assert len(o["a_wh"]) == o["x"].shape[0] and o["feasible"].all()
    s = ridepop.simulate({"k_s": 20000.0}, duration=0.5)
    assert len(s["t"]) == 1000 and s["metrics"]["a_wh"] > 0
    with pytest.raises(ValueError, match="nsga4"):
        ridepop.problem("bnh", algorithm="nsga4")


def test_a_callback_sees_every_generation_and_can_end_the_run():
    seen = []
    full = ridepop.problem("bnh", pop=40, generations=20, callback=seen.append)
    assert [s["generation"] for s in seen] == list(range(21))
    assert [s["evaluations"] for s in seen] == list(full["history"]["evaluations"])
    assert seen[-1]["best"].shape == (2,) and seen[-1]["non_dominated"] > 0
    # False after generation 5 ends the run there: its result is the 5-generation run's.
    stop = ridepop.problem("bnh", pop=40, generations=20, callback=lambda s: s["generation"] < 5)
    five = ridepop.problem("bnh", pop=40, generations=5)
    assert len(stop["history"]["generation"]) == 6 and stop["evaluations"] == five["evaluations"]
    assert np.array_equal(stop["f"], five["f"]), "the same front as a run of 5 generations"
    steps = []
    o = ridepop.optimize(pop=8, generations=3, duration=0.5, backend="cpu",
                         callback=lambda s: steps.append(s["generation"]) or s["generation"] < 1)
    assert steps == [0, 1] and o["evaluations"] == 16

    class Enough(Exception):
        pass

    def fail(s):
        if s["generation"] == 2:
            raise Enough("from the callback")

    with pytest.raises(Enough, match="from the callback"):
        ridepop.problem("bnh", pop=40, generations=20, callback=fail)
    with pytest.raises(ValueError, match=r"^callback = 5 is not valid: expected a function"):
        ridepop.problem("bnh", callback=5)


def test_the_split_of_a_runs_time_fits_inside_its_wall_time():
    started = time.perf_counter()
    o = ridepop.optimize(pop=40, generations=3, duration=0.5, backend="cpu")
    wall = time.perf_counter() - started
    t = o["seconds"]
    assert set(t) == {"evaluation", "selection", "variation"}
    # Every generation ranks its candidates and makes children; four backend calls evaluate.
    assert all(v > 0 for v in t.values()), t
    assert sum(t.values()) < wall, (t, wall)
    r = ridepop.problem("dtlz2", algorithm="mopso-cd", pop=200, generations=5)
    assert set(r["seconds"]) == {"selection", "variation"}
    assert all(v > 0 for v in r["seconds"].values()), r["seconds"]


def test_ctrl_c_stops_a_long_evaluate_and_keeps_the_finished_rows():
    import signal

    # About 2 s of work on two cores; Ctrl-C comes after 0.2 s.
    k_s = np.linspace(12000.0, 35000.0, 24000)
    designs = {"k_s": k_s, "tag": np.array([f"d{i}" for i in range(k_s.size)])}
    timer = threading.Timer(0.2, lambda: signal.raise_signal(signal.SIGINT))
    started = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as stopped:
            ridepop.evaluate(designs, speeds_kmh=[60, 80], duration=5.0, backend="cpu")
    finally:
        timer.cancel()
    assert time.perf_counter() - started < 5.0
    # The rows that finished (whole chunks of designs), with their design columns, as the
    # same designs evaluated again give them.
    partial = stopped.value.partial
    done = len(partial["a_wh"])
    assert 0 < done < 2 * k_s.size and done % 2 == 0
    assert list(partial)[:4] == ["k_s", "tag", "speed_kmh", "road_seed"]
    kept = np.arange(done // 2)
    np.testing.assert_array_equal(partial["tag"], np.repeat([f"d{i}" for i in kept], 2))
    again = ridepop.evaluate({"k_s": k_s[kept[-3:]]}, speeds_kmh=[60, 80], duration=5.0,
                             backend="cpu")
    for name in ("speed_kmh", "a_wh", "vdv_h", "feasible"):
        np.testing.assert_array_equal(partial[name][-6:], again[name])


def test_ctrl_c_stops_an_optimisation_and_keeps_the_last_generation():
    import signal

    # Far more generations than run in 0.3 s; Ctrl-C stops the run between generations.
    timer = threading.Timer(0.3, lambda: signal.raise_signal(signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as stopped:
            ridepop.problem("zdt1", pop=200, generations=1_000_000)
    finally:
        timer.cancel()
    partial = stopped.value.partial
    generations = partial["history"]["generation"]
    assert 0 < generations[-1] < 1_000_000
    assert partial["evaluations"] == 200 * (generations[-1] + 1)
    assert partial["x"].shape[0] == partial["f"].shape[0] > 0
    # The front is that generation's: the same run stopped there by its length.
    again = ridepop.problem("zdt1", pop=200, generations=int(generations[-1]))
    np.testing.assert_array_equal(partial["f"], again["f"])


def test_evaluate_and_optimize_warn_of_runs_that_diverged():
    # Both returned NaN rows or an empty front without a word, where the CLI notes them.
    with pytest.warns(RuntimeWarning, match=r"^2 of 4 runs diverged: their metrics are NaN"):
        rows = ridepop.evaluate({"k_s": [2e4, 3e4]}, speeds_kmh=[80, 1000], road_class="H",
                                duration=0.5, backend="cpu")
    assert np.isnan(rows["a_wh"][1]) and not rows["feasible"][1]
    with pytest.warns(RuntimeWarning, match=r"^16 designs of the 16 evaluated had a run that diverged"):
        front = ridepop.optimize(pop=8, generations=1, duration=0.5, road_class="H",
                                 speeds_kmh=[1000], backend="cpu")
    assert front["x"].shape == (0, 4) and "diverged" not in front
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ridepop.evaluate({"k_s": [2e4]}, duration=0.5, backend="cpu")
        ridepop.optimize(pop=8, generations=1, duration=0.5, backend="cpu")


def test_a_run_that_diverges_warns_why():
    # Class H at 1000 km/h lifts the wheel past k_t/k_tnl, where the tyre law stops pulling.
    with pytest.warns(RuntimeWarning, match=r"the run diverged: .* past k_t/k_tnl = 0\.667 m"):
        s = ridepop.simulate({"k_s": 20000.0}, road_class="H", speed_kmh=1000.0, duration=0.5)
    assert np.isnan(s["metrics"]["a_wh"]) and "diverged" not in s
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ridepop.simulate({"k_s": 20000.0}, duration=0.5)["metrics"]["a_wh"] > 0


def test_several_seeds_on_a_road_without_randomness_are_warned_of():
    # A step is the same road for every seed: the rows are copies, as the CLI's note says.
    design = {"k_s": [2e4]}
    with pytest.warns(UserWarning, match=r"^the step road is the same for every road seed, so its 2 seeds give 2 identical runs"):
        rows = ridepop.evaluate(design, road="step", road_seeds=[0, 1], duration=0.5, backend="cpu")
    np.testing.assert_array_equal(rows["a_wh"][0], rows["a_wh"][1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ridepop.evaluate(design, road="iso8608", road_seeds=[0, 1], duration=0.5, backend="cpu")
        ridepop.evaluate(design, road="bump", road_seeds=[3], duration=0.5, backend="cpu")
    with pytest.warns(UserWarning, match=r"^the bump road is the same for every road seed"):
        ridepop.optimize(road="bump", road_seeds=[0, 1], pop=8, generations=1, duration=0.2, backend="cpu")
