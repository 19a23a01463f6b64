"""The shipped robustness study and the study-file forms it uses: a scenario stage as a list of whole
tables (one axis), an ablation whose scenario points are checked only where they run, and method
parameters given one value fixed in an ablation."""

import json
import textwrap
from collections import Counter

import pandas as pd
import pytest

from iocbench.report import severity as V
from iocbench.study.spec import StudyError, load_study

HEAD = """
name = "abl"
mode = "ablation"
"systems, N, profiles" = [["sys1", 12, "constant"], ["sys1", 12, "sys1_phases2"], ["planar-reach", 12, "constant"]]
Ts = 0.1
D_train = 2
D_val = 1
D_test = 1
demonstrator = [{kind = "optimal"}, {kind = "mpc", horizon = 5}, {kind = "noisy", actuation_noise = 0.1}]
"""
OBS = 'observation = [{}, {states = ["x1", "x2", "x3"]}, {every = 2}]\n'
TAIL = """
[base]
"systems, N, profiles" = ["sys1", 12, "constant"]

[[methods]]
name = "ttd-ioc"
beta_f = 1.2
beta_s = 0.6
"""


def write(tmp_path, text):
    path = tmp_path / "abl.toml"
    path.write_text(textwrap.dedent(text))
    return path


def test_a_stage_as_a_list_of_tables_is_one_axis_of_whole_tables(tmp_path):
    cells = load_study(write(tmp_path, HEAD + OBS + TAIL)).cells()
    scen = [(c.system, c.profile, c.scenario["demonstrator"].get("kind"), c.scenario["observation"]) for c in cells]
    assert len(cells) == 7  # nominal, 2 profile-axis points, 2 demonstrators, 2 observations
    assert ("sys1", "constant", "mpc", {}) in scen and ("sys1", "constant", "optimal", {"every": 2}) in scen
    mpc = next(c for c in cells if c.scenario["demonstrator"]["kind"] == "mpc")
    assert mpc.scenario["demonstrator"] == {"kind": "mpc", "horizon": 5}
    # planar-reach runs only at the nominal scenario: sys1's state names are never checked against it
    assert [c.scenario["observation"] for c in cells if c.system == "planar-reach"] == [{}]
    # the parameters given one value are fixed, not varied around the method's defaults (beta_s = 0 with
    # beta_f = 1.2 would be rejected by the method)
    assert {(c.method_params["beta_f"], c.method_params["beta_s"]) for c in cells} == {(1.2, 0.6)}


@pytest.mark.parametrize(
    "obs, message",
    [
        ('observation = [{}, {states = ["x1", "nope"]}]\n', "key 'observation.states': value 'nope'"),
        ("observation = [{}, {every = 0}]\n", "key 'observation.every': value 0"),
        ('observation = [{}, "every"]\n', "key 'observation': value [{}, 'every']: a list of tables"),
        ("observation = []\n", "key 'observation': value []"),
    ],
)
def test_a_bad_point_of_a_stage_list_is_rejected_in_one_line(tmp_path, obs, message):
    with pytest.raises(StudyError) as err:
        load_study(write(tmp_path, HEAD + obs + TAIL))
    assert "\n" not in str(err.value) and message in str(err.value)


def test_a_grid_still_checks_every_scenario_point_against_every_system(tmp_path):
    text = (HEAD + OBS + TAIL).replace('mode = "ablation"\n', "").replace(TAIL.split("[[methods]]")[0], "\n")
    with pytest.raises(StudyError, match="unknown state of system 'planar-reach'"):
        load_study(write(tmp_path, text))


@pytest.mark.parametrize("name, severities, seeds", [("robustness_quick", 3, 1), ("robustness_full", 4, 5)])
def test_shipped_robustness_studies_cover_every_axis(name, severities, seeds):
    study = load_study(name)
    cells = study.cells()
    methods = {c.method for c in cells}
    assert {"maxent-ioc", "phase-ioc", "recovery-matrix", "bilevel", "spioc", "smoothed"} <= methods
    assert {c.system for c in cells} == {"sys1", "planar-reach"}
    assert len(study.seeds) == seeds and study.report["reproduction"] is True  # in the reproduction and the reference
    rows = V.annotate(
        pd.DataFrame([{"system": c.system, "profile": c.profile, "scenario": json.dumps(c.scenario)} for c in cells])
    )
    assert V.COMBINED not in set(rows["axis"])
    levels = {a: g["severity"].nunique() + 1 for a, g in rows.groupby("axis") if a != V.NOMINAL}  # + nominal
    wanted = {"states hidden", "states hidden, noisy", "every k", "missing", "noise per channel", "outliers",
              "MPC demonstrator", "noisy demonstrator", "model mismatch", "multiphase weights"}  # fmt: skip
    assert set(levels) == wanted
    assert all(n >= severities for n in levels.values()), levels
    # every method on every point
    per_point = Counter((c.system, c.profile, str(c.scenario)) for c in cells)
    assert set(per_point.values()) == {len(methods) * seeds}
